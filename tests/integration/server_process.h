// The real fracrecond binary as a child process on loopback, for the tests
// that must kill it, measure its memory or read its log output
// (server_restart_test, server_hostile_input_test, server_phi_test).
// Header-only, like server_test_fixtures.h.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fracrecon::testing {

// Where CMake puts fracrecond (the test targets depend on it).
inline std::filesystem::path FracrecondBinary() {
  return std::filesystem::path(FRACRECON_BINARY_DIR) / "bin" / "fracrecond";
}

class ServerProcess {
 public:
  struct Options {
    std::filesystem::path data_dir;
    std::filesystem::path log_file;  // stdout and stderr, appended
    std::vector<std::string> extra_args = {};
    std::chrono::seconds start_timeout{30};
  };

  // Starts fracrecond on 127.0.0.1 with ephemeral ports and --no-auth, and
  // waits for its "listening" line. Null (with `why`) when it does not come.
  static std::unique_ptr<ServerProcess> Start(const Options& options, std::string* why = nullptr) {
    std::unique_ptr<ServerProcess> server(new ServerProcess());
    server->log_file_ = options.log_file;
    std::error_code ec;
    const auto log_size =
        std::filesystem::exists(options.log_file, ec) ? std::filesystem::file_size(options.log_file, ec) : 0;
    std::vector<std::string> args = {FracrecondBinary().string(),
                                     "--data-dir",
                                     options.data_dir.string(),
                                     "--grpc-host",
                                     "127.0.0.1",
                                     "--grpc-port",
                                     "0",
                                     "--http-host",
                                     "127.0.0.1",
                                     "--http-port",
                                     "0",
                                     "--no-auth"};
    args.insert(args.end(), options.extra_args.begin(), options.extra_args.end());
    // Everything the child needs is made before fork: between fork and exec
    // it may only make async-signal-safe calls (the parent has threads).
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const std::string log_path = options.log_file.string();
    const pid_t pid = ::fork();
    if (pid < 0) {
      if (why != nullptr) *why = "fork failed";
      return nullptr;
    }
    if (pid == 0) {
      const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        ::dup2(fd, 1);
        ::dup2(fd, 2);
        ::close(fd);
      }
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    server->pid_ = pid;
    // The line: "fracrecond listening grpc=127.0.0.1:PORT http=127.0.0.1:PORT ...".
    const std::regex listening(R"(fracrecond listening grpc=[^:\s]+:(\d+) http=[^:\s]+:(-?\d+))");
    const auto deadline = std::chrono::steady_clock::now() + options.start_timeout;
    std::string s;  // what this start printed so far
    while (std::chrono::steady_clock::now() < deadline) {
      std::ifstream in(options.log_file, std::ios::binary);
      in.seekg(static_cast<std::streamoff>(log_size));
      std::stringstream text;
      text << in.rdbuf();
      std::smatch m;
      s = text.str();
      if (std::regex_search(s, m, listening)) {
        server->grpc_port_ = std::stoi(m[1]);
        server->http_port_ = std::stoi(m[2]);
        return server;
      }
      int status = 0;
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        server->pid_ = -1;
        if (why != nullptr) *why = "fracrecond exited during start-up:\n" + s;
        return nullptr;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (why != nullptr) {
      // What it printed instead (the end of it): a torn or missing line shows here.
      constexpr size_t kShown = 4096;
      *why = "fracrecond did not say it was listening within the timeout; it printed:\n" +
             (s.size() > kShown ? "..." + s.substr(s.size() - kShown) : s);
    }
    return nullptr;  // the destructor kills it
  }

  ~ServerProcess() { Kill(); }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int grpc_port() const { return grpc_port_; }
  int http_port() const { return http_port_; }
  pid_t pid() const { return pid_; }
  std::string grpc_address() const { return "127.0.0.1:" + std::to_string(grpc_port_); }

  // Still running (not exited, not crashed)?
  bool Alive() {
    if (pid_ < 0) return false;
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      exit_status_ = status;
      pid_ = -1;
      return false;
    }
    return true;
  }
  int exit_status() const { return exit_status_; }

  // SIGKILL and reap: nothing of the process runs after this returns.
  void Kill() { Signal(SIGKILL); }
  // SIGTERM (graceful shutdown) and reap; SIGKILL after `grace`.
  void Stop(std::chrono::seconds grace = std::chrono::seconds(20)) {
    if (pid_ < 0) return;
    ::kill(pid_, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + grace;
    while (std::chrono::steady_clock::now() < deadline) {
      if (!Alive()) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    Kill();
  }

  // Peak and current resident set size in KiB (/proc/PID/status VmHWM, VmRSS).
  long PeakRssKib() const { return StatusField("VmHWM:"); }
  long RssKib() const { return StatusField("VmRSS:"); }

 private:
  ServerProcess() = default;
  void Signal(int signal) {
    if (pid_ < 0) return;
    ::kill(pid_, signal);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    exit_status_ = status;
    pid_ = -1;
  }
  long StatusField(const std::string& name) const {
    if (pid_ < 0) return -1;
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    for (std::string line; std::getline(in, line);) {
      if (line.rfind(name, 0) == 0) return std::strtol(line.c_str() + name.size(), nullptr, 10);
    }
    return -1;
  }

  pid_t pid_ = -1;
  int exit_status_ = 0;
  int grpc_port_ = 0;
  int http_port_ = 0;
  std::filesystem::path log_file_;
};

}  // namespace fracrecon::testing
