// fracrecon: command-line front end of the reconstruction engine.
#include <cstdlib>
#include <iostream>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "client/commands.h"

int main(int argc, char** argv) {
  CLI::App app{"fracrecon: virtual reconstruction of comminuted tibial plafond fractures from CT"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("fracrecon ") + FRACRECON_VERSION);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "debug logging");
  app.parse_complete_callback([&] {
    spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::info);
  });

  fracrecon::cli::CommandContext context;
  fracrecon::cli::AddInspectCommand(app, context);
  fracrecon::cli::AddPhantomCommand(app, context);
  fracrecon::cli::AddEvaluateCommand(app, context);
  fracrecon::cli::AddSegmentCommand(app, context);
  fracrecon::cli::AddClassifyCommand(app, context);
  fracrecon::cli::AddReconstructCommand(app, context);
#ifdef FRACRECON_WITH_REMOTE
  fracrecon::cli::AddRemoteCommands(app, context);
#endif

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return context.exit_code;
}
