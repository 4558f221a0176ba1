#!/usr/bin/env python3
"""A real PACS pushes to fracrecond: Debian's Orthanc started on loopback with a
temporary configuration (its own HTTP and DICOM ports, temporary storage, a
modality entry for fracrecond's C-STORE SCP), both series of a phantom case
uploaded to Orthanc over its REST API (POST /instances), sent by Orthanc to
fracrecond (POST /modalities/fracrecon/store), listed by fracrecond as complete
after its quiet period, and a job created from the two received series, run to
the end and its result read, all through fracrecond's REST API.

Skips (exit 77) with a message when Orthanc is not installed (script/bootstrap
installs the `orthanc` package). Python 3 standard library only. Run by CTest
(integration_python_orthanc).
"""
import base64
import json
import pathlib
import shutil
import subprocess
import time
import urllib.error
import urllib.request

import fracrecon_harness as harness

QUIET_S = 2
ORTHANC_AET = "ORTHANCTEST"


def find_orthanc():
    for candidate in ("/usr/sbin/Orthanc", shutil.which("Orthanc") or ""):
        if candidate and pathlib.Path(candidate).exists():
            return candidate
    harness.skip("Orthanc is not installed (apt-get install orthanc; script/bootstrap installs it)")


class Orthanc:
    def __init__(self, binary, work, dicom_port_of_fracrecond):
        self.http_port = harness.free_port()
        self.dicom_port = harness.free_port()
        self.user, self.password = "fracrecon-test", "not-a-secret"
        config = {
            "Name": "fracrecon-test-pacs",
            "StorageDirectory": str(work / "storage"),
            "IndexDirectory": str(work / "storage"),
            "HttpPort": self.http_port,
            "DicomPort": self.dicom_port,
            "DicomAet": ORTHANC_AET,
            "RemoteAccessAllowed": False,
            "AuthenticationEnabled": True,
            "RegisteredUsers": {self.user: self.password},
            "Plugins": [],
            "DicomModalities": {"fracrecon": ["FRACRECON", "127.0.0.1", dicom_port_of_fracrecond]},
            "DicomScuTimeout": 30,
            "StorageCompression": False,
            "HttpsVerifyPeers": False,
        }
        (work / "orthanc.json").write_text(json.dumps(config, indent=2))
        self.log_path = work / "orthanc.log"
        self.process = subprocess.Popen([binary, f"--logfile={self.log_path}", str(work / "orthanc.json")],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                break
            try:
                status, system = self.call("GET", "/system")
                if status == 200:
                    self.version = system.get("Version", "?")
                    return
            except (urllib.error.URLError, ConnectionError):
                pass
            time.sleep(0.2)
        self.stop()
        harness.fail("Orthanc did not start:\n" + (self.log_path.read_text() if self.log_path.exists() else ""))

    def call(self, method, path, body=None, content_type="application/json"):
        data = body if isinstance(body, (bytes, type(None))) else json.dumps(body).encode()
        request = urllib.request.Request(f"http://127.0.0.1:{self.http_port}{path}", data=data, method=method)
        credentials = base64.b64encode(f"{self.user}:{self.password}".encode()).decode()
        request.add_header("Authorization", f"Basic {credentials}")
        if data is not None:
            request.add_header("Content-Type", content_type)
        try:
            with urllib.request.urlopen(request, timeout=120) as response:
                payload = response.read()
                return response.status, json.loads(payload) if payload else None
        except urllib.error.HTTPError as error:
            return error.code, error.read().decode(errors="replace")

    def stop(self):
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def main():
    args = harness.arguments(__doc__.splitlines()[0])
    orthanc_binary = find_orthanc()
    case = harness.phantom_case(args.fracrecon, args.work / "case")
    dicom_port = harness.free_port()
    server_args = ["--dicom-port", str(dicom_port), "--dicom-allow", ORTHANC_AET, "--dicom-quiet-s", str(QUIET_S)]
    with harness.Server(args.fracrecond, args.work / "data", server_args) as server:
        (args.work / "orthanc").mkdir()
        orthanc = Orthanc(orthanc_binary, args.work / "orthanc", dicom_port)
        try:
            print(f"Orthanc {orthanc.version} on HTTP {orthanc.http_port}, DICOM {orthanc.dicom_port}", flush=True)
            # Upload both series to Orthanc, one instance per POST /instances.
            orthanc_series = {}
            for role in ("fractured", "intact"):
                files = sorted((case / role).iterdir())
                for path in files:
                    status, answer = orthanc.call("POST", "/instances", path.read_bytes(), "application/dicom")
                    harness.check(status == 200 and answer.get("Status") in ("Success", "AlreadyStored"),
                                  f"Orthanc refused {role}/{path.name}: {status} {answer}")
                    orthanc_series[role] = answer["ParentSeries"]
                status, info = orthanc.call("GET", f"/series/{orthanc_series[role]}")
                harness.check(status == 200 and len(info["Instances"]) == len(files),
                              f"Orthanc holds {len(info.get('Instances', []))} of {len(files)} {role} instances")
            uids = {}
            for role, orthanc_id in orthanc_series.items():
                status, tags = orthanc.call("GET", f"/series/{orthanc_id}")
                uids[role] = tags["MainDicomTags"]["SeriesInstanceUID"]

            # C-ECHO, then Orthanc pushes both series to fracrecond's C-STORE SCP.
            status, _ = orthanc.call("POST", "/modalities/fracrecon/echo", {})
            harness.check(status == 200, f"C-ECHO from Orthanc to fracrecond failed: {status}")
            sent_at = time.monotonic()
            for role, orthanc_id in orthanc_series.items():
                status, answer = orthanc.call("POST", "/modalities/fracrecon/store",
                                              {"Resources": [orthanc_id], "Synchronous": True})
                harness.check(status == 200, f"Orthanc could not send the {role} series: {status} {answer}")
                harness.check(answer.get("FailedInstancesCount", 0) == 0, f"{role}: {answer}")
            print(f"Orthanc sent both series in {time.monotonic() - sent_at:.1f} s", flush=True)

            # Received, but complete only after the quiet period.
            status, listed = server.rest("GET", "/v1/received-series")
            harness.check(status == 200, f"list: {status} {listed}")
            by_uid = {s["series_instance_uid"]: s for s in listed.get("series", [])}
            for role, uid in uids.items():
                harness.check(uid in by_uid, f"fracrecond did not receive the {role} series")
                harness.check(by_uid[uid]["files"] == len(list((case / role).iterdir())),
                              f"{role}: {by_uid[uid]['files']} files received")
            deadline = time.monotonic() + QUIET_S + 30
            while True:
                status, listed = server.rest("GET", "/v1/received-series?complete_only=true")
                complete = {s["series_instance_uid"] for s in listed.get("series", [])}
                if set(uids.values()) <= complete:
                    break
                harness.check(time.monotonic() < deadline, "received series never became complete")
                time.sleep(0.5)
            harness.check(time.monotonic() - sent_at >= QUIET_S * 0.9, "complete before the quiet period")

            status, job = server.rest("POST", "/v1/jobs", {
                "request_id": "from-orthanc", "display_name": "pushed by Orthanc",
                "fractured_series_instance_uid": uids["fractured"],
                "intact_series_instance_uid": uids["intact"]})
            harness.check(status == 201, f"CreateJob from received series: {status} {job}")
            harness.check(all(s["committed"] for s in job["series"]) and len(job["series"]) == 2,
                          f"series not committed: {job['series']}")
            started = time.monotonic()
            status, job = server.rest("POST", f"/v1/jobs/{job['job_id']}:start")
            harness.check(status == 200, f"start: {status} {job}")
            while job["state"] not in ("JOB_STATE_SUCCEEDED", "JOB_STATE_FAILED", "JOB_STATE_CANCELLED"):
                harness.check(time.monotonic() - started < args.timeout_s, f"job still {job['state']}")
                time.sleep(1)
                status, job = server.rest("GET", f"/v1/jobs/{job['job_id']}")
            harness.check(job["state"] == "JOB_STATE_SUCCEEDED", f"job ended {job['state']}: {job.get('error')}")
            status, result = server.rest("GET", f"/v1/jobs/{job['job_id']}/result")
            harness.check(status == 200, f"result: {status}")
            fragments = result["result"]["fragments"]
            harness.check(result["result"]["schema"] == "fracrecon.result/v1" and len(fragments) >= 2,
                          f"result: {len(fragments)} fragments")
            print(f"job {job['job_id']} from Orthanc's push succeeded in {time.monotonic() - started:.1f} s: "
                  f"{len(fragments)} fragments, base {result['result']['base_fragment']}", flush=True)
        except SystemExit:
            if orthanc.log_path.exists():
                print("Orthanc log (tail):\n" + orthanc.log_path.read_text()[-3000:], flush=True)
            raise
        finally:
            orthanc.stop()
    harness.passed(args)


if __name__ == "__main__":
    main()
