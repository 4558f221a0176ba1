"""Shared by the Python integration tests (tests/python/*_test.py): command-line
arguments, a phantom case written by `fracrecon phantom`, and fracrecond started
on loopback with a bearer token. Python 3 standard library only.

A test that cannot run here (a module or program missing) calls skip(), which
exits with 77: CTest reports the test as skipped (SKIP_RETURN_CODE 77) with the
message.
"""
import argparse
import json
import os
import pathlib
import re
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

SKIP = 77


def skip(message):
    print(f"SKIP: {message}", flush=True)
    sys.exit(SKIP)


def fail(message):
    print(f"FAIL: {message}", flush=True)
    sys.exit(1)


def check(condition, message):
    if not condition:
        fail(message)


def arguments(description):
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--fracrecond", required=True, help="the fracrecond executable")
    parser.add_argument("--fracrecon", required=True, help="the fracrecon CLI (writes the phantom)")
    parser.add_argument("--proto", required=True, help="the proto/ directory")
    parser.add_argument("--work", required=True, help="scratch directory (emptied first)")
    parser.add_argument("--timeout-s", type=float, default=600, help="longest wait for the job")
    args = parser.parse_args()
    work = pathlib.Path(args.work)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    args.work = work
    return args


def passed(args):
    """Prints PASS and removes the scratch directory (kept when FRACRECON_KEEP_TEST_FILES is set)."""
    if not os.environ.get("FRACRECON_KEEP_TEST_FILES"):
        shutil.rmtree(args.work, ignore_errors=True)
    print("PASS", flush=True)


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def phantom_case(fracrecon, out, seed=3, fragments=4):
    """A small phantom case: out/fractured and out/intact DICOM series."""
    started = time.monotonic()
    subprocess.run([fracrecon, "phantom", "--out", str(out), "--seed", str(seed), "--fragments",
                    str(fragments), "--size", "small"], check=True, stdout=subprocess.DEVNULL)
    for role in ("fractured", "intact"):
        check(any((out / role).iterdir()), f"phantom wrote no {role} series")
    print(f"phantom case written in {time.monotonic() - started:.1f} s", flush=True)
    return out


class Server:
    """fracrecond on 127.0.0.1 with ephemeral gRPC and REST ports and one bearer token."""

    def __init__(self, binary, data_dir, extra=()):
        self.data_dir = pathlib.Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        created = subprocess.run([binary, "--data-dir", str(self.data_dir), "token", "create", "python-test"],
                                 check=True, capture_output=True, text=True)
        self.token = created.stdout.strip().splitlines()[-1]
        self.log_path = self.data_dir / "fracrecond.log"
        self.log = open(self.log_path, "w")
        self.process = subprocess.Popen(
            [binary, "--data-dir", str(self.data_dir), "--grpc-host", "127.0.0.1", "--grpc-port", "0",
             "--http-host", "127.0.0.1", "--http-port", "0", *extra],
            stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        pattern = re.compile(r"fracrecond listening grpc=([\d.]+):(\d+) http=([\d.]+):(-?\d+)")
        while time.monotonic() < deadline:
            match = pattern.search(self.log_path.read_text())
            if match:
                self.grpc = f"{match.group(1)}:{match.group(2)}"
                self.http = f"http://{match.group(3)}:{match.group(4)}"
                return
            if self.process.poll() is not None:
                break
            time.sleep(0.1)
        self.stop()
        fail("fracrecond did not start:\n" + self.log_path.read_text())

    def rest(self, method, path, body=None, content_type="application/json"):
        """(status, parsed JSON or raw bytes) of one REST call with the token."""
        data = body if isinstance(body, (bytes, type(None))) else json.dumps(body).encode()
        request = urllib.request.Request(self.http + path, data=data, method=method)
        request.add_header("Authorization", f"Bearer {self.token}")
        if data is not None:
            request.add_header("Content-Type", content_type)
        try:
            with urllib.request.urlopen(request, timeout=60) as response:
                status, payload, kind = response.status, response.read(), response.headers.get("Content-Type", "")
        except urllib.error.HTTPError as error:
            status, payload, kind = error.code, error.read(), error.headers.get("Content-Type", "")
        return status, (json.loads(payload) if "json" in kind and payload else payload)

    def stop(self):
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.log.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        if exc[0] is not None:
            print("fracrecond log (tail):\n" + self.log_path.read_text()[-4000:], flush=True)
        return False
