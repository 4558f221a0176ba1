#!/usr/bin/env python3
"""A client in another language: Python gRPC stubs generated at test time from
proto/fracrecon/v1 with Debian's tools (protoc + grpc_python_plugin from
protobuf-compiler-grpc, or python3-grpc-tools), then a whole job against a real
fracrecond on loopback: health check, create (idempotent), upload both series of
a phantom case in chunks with SHA-256, commit, start, watch to the end, get the
result and download result.json, checking it against GetResult.

Skips (exit 77) with a message when python3-grpcio / python3-protobuf or a
Python gRPC code generator are absent. Run by CTest (integration_python_grpc_client).
"""
import hashlib
import importlib
import json
import pathlib
import shutil
import subprocess
import sys
import time

import fracrecon_harness as harness

CHUNK = 256 * 1024


def generate_stubs(proto_dir, out):
    """fracrecon/v1/*_pb2.py and *_pb2_grpc.py under `out`; the generator used."""
    protos = sorted(str(p.relative_to(proto_dir)) for p in (proto_dir / "fracrecon" / "v1").glob("*.proto"))
    plugin = shutil.which("grpc_python_plugin")
    protoc = shutil.which("protoc")
    if protoc and plugin:
        command = [protoc, f"--proto_path={proto_dir}", "--proto_path=/usr/include", f"--python_out={out}",
                   f"--grpc_out={out}", f"--plugin=protoc-gen-grpc={plugin}", *protos]
        generator = "protoc + grpc_python_plugin"
    else:
        try:
            importlib.import_module("grpc_tools.protoc")
        except ImportError:
            harness.skip("no Python gRPC code generator: apt-get install protobuf-compiler-grpc "
                         "(protoc, grpc_python_plugin) or python3-grpc-tools")
        command = [sys.executable, "-m", "grpc_tools.protoc", f"--proto_path={proto_dir}",
                   f"--python_out={out}", f"--grpc_python_out={out}", *protos]
        generator = "python3 -m grpc_tools.protoc"
    subprocess.run(command, check=True)
    return generator


def main():
    args = harness.arguments(__doc__.splitlines()[0])
    try:
        import grpc  # noqa: F401  (python3-grpcio)
        import google.protobuf  # noqa: F401  (python3-protobuf)
    except ImportError as error:
        harness.skip(f"{error.name} is not importable by {sys.executable}: "
                     "apt-get install python3-grpcio python3-protobuf (script/bootstrap installs them)")
    import grpc

    stubs = args.work / "stubs"
    stubs.mkdir()
    generator = generate_stubs(pathlib.Path(args.proto), stubs)
    sys.path.insert(0, str(stubs))
    from fracrecon.v1 import reconstruction_pb2 as pb
    from fracrecon.v1 import reconstruction_pb2_grpc as pb_grpc
    print(f"stubs generated with {generator}; grpcio {grpc.__version__}", flush=True)

    case = harness.phantom_case(args.fracrecon, args.work / "case")
    with harness.Server(args.fracrecond, args.work / "data") as server:
        channel = grpc.insecure_channel(server.grpc)
        grpc.channel_ready_future(channel).result(timeout=30)
        metadata = (("authorization", f"Bearer {server.token}"),)
        stub = pb_grpc.ReconstructionStub(channel)

        # The standard health service, called without generated health stubs
        # (HealthCheckRequest{} is empty; the answer's field 1 is 1 = SERVING).
        check_health = channel.unary_unary("/grpc.health.v1.Health/Check",
                                           request_serializer=lambda _: b"", response_deserializer=bytes)
        harness.check(check_health(None, timeout=10) == b"\x08\x01", "health: not SERVING")

        # Without the token: UNAUTHENTICATED.
        try:
            stub.GetJob(pb.GetJobRequest(job_id="j-none"), timeout=10)
            harness.fail("GetJob without a token succeeded")
        except grpc.RpcError as error:
            harness.check(error.code() == grpc.StatusCode.UNAUTHENTICATED, f"no token: {error.code()}")

        create = pb.CreateJobRequest(request_id="python-client-1", display_name="python phantom")
        job = stub.CreateJob(create, metadata=metadata, timeout=30)
        again = stub.CreateJob(create, metadata=metadata, timeout=30)
        harness.check(job.job_id == again.job_id, "CreateJob is not idempotent by request_id")
        harness.check(job.state == pb.JOB_STATE_CREATED, f"new job state {job.state}")

        started = time.monotonic()
        for role, name in ((pb.SERIES_ROLE_FRACTURED, "fractured"), (pb.SERIES_ROLE_INTACT, "intact")):
            files = sorted((case / name).iterdir())

            def requests():
                for path in files:
                    data = path.read_bytes()
                    digest = hashlib.sha256(data).hexdigest()
                    for offset in range(0, len(data), CHUNK):
                        last = offset + CHUNK >= len(data)
                        yield pb.UploadSeriesRequest(job_id=job.job_id, role=role, file_name=path.name,
                                                     offset=offset, data=data[offset:offset + CHUNK],
                                                     finish_file=last, sha256=digest if last else "")

            uploaded = stub.UploadSeries(requests(), metadata=metadata, timeout=120)
            harness.check(len(uploaded.files) == len(files), f"{name}: {len(uploaded.files)} of {len(files)} stored")
            harness.check(uploaded.files[0].sha256 == hashlib.sha256(files[0].read_bytes()).hexdigest(),
                          f"{name}: the server's SHA-256 differs")
            series = stub.CommitSeries(pb.CommitSeriesRequest(job_id=job.job_id, role=role),
                                       metadata=metadata, timeout=120)
            harness.check(series.committed and series.files == len(files), f"{name}: not committed")
            harness.check(list(series.dimensions)[2] == len(files), f"{name}: dimensions {list(series.dimensions)}")
        print(f"uploaded and committed both series in {time.monotonic() - started:.1f} s", flush=True)

        stub.StartJob(pb.StartJobRequest(job_id=job.job_id), metadata=metadata, timeout=30)
        stages_seen, last = set(), None
        for event in stub.WatchJob(pb.WatchJobRequest(job_id=job.job_id), metadata=metadata,
                                   timeout=args.timeout_s):
            if event.stage:
                stages_seen.add(event.stage)
            last = event
        harness.check(last is not None and last.state == pb.JOB_STATE_SUCCEEDED,
                      f"job ended {pb.JobState.Name(last.state) if last else 'without events'}: "
                      f"{last.error.message if last else ''}")
        done = stub.GetJob(pb.GetJobRequest(job_id=job.job_id), metadata=metadata, timeout=30)
        harness.check(done.state == pb.JOB_STATE_SUCCEEDED, "GetJob disagrees with WatchJob")
        harness.check(all(s.state == pb.STAGE_STATE_DONE for s in done.stages), "a stage is not done")
        harness.check(len(stages_seen) >= 2, f"the watch reported stages {sorted(stages_seen)}")
        print(f"job {job.job_id} succeeded in {time.monotonic() - started:.1f} s; stages {sorted(stages_seen)}",
              flush=True)

        result = stub.GetResult(pb.GetResultRequest(job_id=job.job_id), metadata=metadata, timeout=30)
        harness.check(result.result.schema == "fracrecon.result/v1", f"schema {result.result.schema!r}")
        harness.check(len(result.result.fragments) >= 2, f"{len(result.result.fragments)} fragments")
        harness.check(any(a.path == "result.json" for a in result.artifacts), "no result.json artifact")
        chunks = list(stub.DownloadArtifact(pb.DownloadArtifactRequest(job_id=job.job_id, path="result.json"),
                                            metadata=metadata, timeout=60))
        data = b"".join(c.data for c in chunks)
        harness.check(hashlib.sha256(data).hexdigest() == chunks[0].sha256, "result.json: SHA-256 mismatch")
        document = json.loads(data)
        harness.check(document["base_fragment"] == result.result.base_fragment, "base fragment differs")
        harness.check(len(document["fragments"]) == len(result.result.fragments), "fragment count differs")
        print(f"result: base {result.result.base_fragment}, {len(result.result.fragments)} fragments, "
              f"global alignment error {result.result.global_alignment_error_mm:.3f} mm", flush=True)
    harness.passed(args)


if __name__ == "__main__":
    main()
