"""The package: its generated modules are what protoc makes of proto/ now, and
the python3-sltune .deb holds them."""

import glob
import os
import shutil
import subprocess

import pytest

from conftest import BUILD, REPO

PROTOS = ["sltune/v1/field_limits.proto", "sltune/v1/version.proto", "sltune/v1/tuner.proto", "sltune/v1/rig.proto"]


def test_the_generated_modules_are_up_to_date_with_proto(tmp_path):
    plugin = shutil.which("grpc_python_plugin")
    assert plugin, "grpc_python_plugin (protobuf-compiler-grpc) is missing"
    subprocess.run(["protoc", "--proto_path", os.path.join(REPO, "proto"), f"--python_out={tmp_path}",
                    f"--grpc_python_out={tmp_path}", f"--plugin=protoc-gen-grpc_python={plugin}", *PROTOS],
                   check=True)
    fresh = sorted(glob.glob(str(tmp_path / "sltune/v1/*.py")))
    assert len(fresh) == 2 * len(PROTOS)
    for path in fresh:
        name = os.path.basename(path)
        built = os.path.join(BUILD, "python", "sltune", "v1", name)
        with open(path, "rb") as a, open(built, "rb") as b:
            assert a.read() == b.read(), f"{built} is stale: rebuild (cmake --build build --target sltune_python)"


def test_the_modules_describe_the_proto_files(tmp_path):
    from google.protobuf import descriptor_pb2
    from sltune.v1 import field_limits_pb2, rig_pb2, tuner_pb2, version_pb2
    out = tmp_path / "set.pb"
    subprocess.run(["protoc", "--proto_path", os.path.join(REPO, "proto"), f"--descriptor_set_out={out}", *PROTOS],
                   check=True)
    described = descriptor_pb2.FileDescriptorSet.FromString(out.read_bytes())
    by_name = {f.name: f for f in described.file}
    for module in (field_limits_pb2, version_pb2, tuner_pb2, rig_pb2):
        embedded = descriptor_pb2.FileDescriptorProto.FromString(module.DESCRIPTOR.serialized_pb)
        assert without_json_names(embedded) == without_json_names(by_name[module.DESCRIPTOR.name])


def without_json_names(file):
    """protoc's descriptor set spells out each field's (and extension's)
    json_name; the generated modules leave it to the runtime. Everything else
    must be equal."""
    def clear(messages):
        for message in messages:
            for field in list(message.field) + list(message.extension):
                field.ClearField("json_name")
            clear(message.nested_type)
    clear(file.message_type)
    for extension in file.extension:  # field_limits.proto's options
        extension.ClearField("json_name")
    return file


def test_the_debian_package_holds_the_package(tmp_path):
    if shutil.which("cpack") is None or shutil.which("dpkg-deb") is None:
        pytest.skip("cpack or dpkg-deb is missing")
    subprocess.run(["cpack", "-G", "DEB", "-D", "CPACK_COMPONENTS_ALL=python", "-D",
                    f"CPACK_PACKAGE_DIRECTORY={tmp_path}"], cwd=BUILD, check=True, capture_output=True)
    debs = glob.glob(str(tmp_path / "python3-sltune_*_all.deb"))
    assert len(debs) == 1
    field = lambda name: subprocess.run(["dpkg-deb", "--field", debs[0], name], check=True, capture_output=True,
                                        text=True).stdout.strip()
    assert field("Package") == "python3-sltune" and field("Architecture") == "all"
    for dependency in ("python3-grpcio", "python3-protobuf", "python3-numpy"):
        assert dependency in field("Depends")
    contents = subprocess.run(["dpkg-deb", "--contents", debs[0]], check=True, capture_output=True,
                              text=True).stdout
    for module in ("sltune/__init__.py", "sltune/client.py", "sltune/_version.py", "sltune/v1/tuner_pb2.py",
                   "sltune/v1/tuner_pb2_grpc.py", "sltune/v1/rig_pb2.py"):
        assert f"./usr/lib/python3/dist-packages/{module}" in contents
    # Unpacked, it imports on its own (no build tree on the path).
    root = tmp_path / "root"
    subprocess.run(["dpkg-deb", "-x", debs[0], str(root)], check=True)
    probe = subprocess.run(["/usr/bin/python3", "-c", "import sltune, sltune.v1.tuner_pb2; print(sltune.__file__,"
                            " sltune.__version__)"], env={"PYTHONPATH": str(root / "usr/lib/python3/dist-packages")},
                           capture_output=True, text=True, check=True)
    assert str(root) in probe.stdout
