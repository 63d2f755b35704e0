"""deploy/k8s/*.yaml against the Kubernetes Job API, offline (issue 19): every field
name and type is checked against the API's own models as Debian ships them
(python3-kubernetes 22.6, generated from the OpenAPI schema of Kubernetes 1.22),
required fields included; then what the sweep needs of the two Jobs (an Indexed
Job whose pods run slice JOB_COMPLETION_INDEX/N, a merge of the same volume, a
non-root user the kubelet can verify). No cluster runs them: they are validated,
not run (deploy/k8s/README.md).
"""

import copy
import glob
import os
import re

import pytest

from conftest import REPO

yaml = pytest.importorskip("yaml", reason="python3-yaml is missing (apt-get install python3-yaml)")
k8s_models = pytest.importorskip("kubernetes.client.models",
                                 reason="python3-kubernetes is missing (apt-get install python3-kubernetes; "
                                        "deploy/setup.sh --tests installs it)")
kubernetes = pytest.importorskip("kubernetes")

MANIFESTS = sorted(glob.glob(os.path.join(REPO, "deploy", "k8s", "*.yaml")))
DOCKERFILE = os.path.join(REPO, "deploy", "docker", "Dockerfile")
SCALARS = {"str": str, "bool": bool, "float": (int, float), "datetime": str, "date": str}


def schema_errors(value, type_name, path):
    """What in `value` does not fit the API type `type_name` (a model class name, or the
    models' own notation: list[T], dict(str, T), str, int, bool, float, object)."""
    if type_name.startswith("list["):
        if not isinstance(value, list):
            return [f"{path}: expected a list ({type_name}), got {type(value).__name__}"]
        return [e for i, item in enumerate(value) for e in schema_errors(item, type_name[5:-1], f"{path}[{i}]")]
    if type_name.startswith("dict("):
        if not isinstance(value, dict):
            return [f"{path}: expected a map ({type_name}), got {type(value).__name__}"]
        item_type = type_name[len("dict("):-1].split(", ", 1)[1]
        return [e for k, item in value.items() for e in schema_errors(item, item_type, f"{path}.{k}")]
    if type_name == "object":  # IntOrString and the like
        return []
    if type_name == "int":
        ok = isinstance(value, int) and not isinstance(value, bool)
        return [] if ok else [f"{path}: expected an integer, got {value!r}"]
    if type_name in SCALARS:
        ok = isinstance(value, SCALARS[type_name]) and (type_name == "bool" or not isinstance(value, bool))
        return [] if ok else [f"{path}: expected {type_name}, got {value!r}"]
    model = getattr(k8s_models, type_name)
    if not isinstance(value, dict):
        return [f"{path}: expected a {type_name} object, got {type(value).__name__}"]
    by_key = {key: attr for attr, key in model.attribute_map.items()}
    errors = []
    for key, item in value.items():
        if key not in by_key:
            errors.append(f"{path}.{key}: no such field in {type_name} (fields: {', '.join(sorted(by_key))})")
        else:
            errors += schema_errors(item, model.openapi_types[by_key[key]], f"{path}.{key}")
    try:  # the models' setters refuse a required field that is missing
        model(**{by_key[k]: v for k, v in value.items() if k in by_key})
    except ValueError as e:
        errors.append(f"{path}: {e}")
    return errors


def manifest_errors(document):
    if document.get("apiVersion") != "batch/v1" or document.get("kind") != "Job":
        return [f"apiVersion/kind: expected batch/v1 Job, got {document.get('apiVersion')} {document.get('kind')}"]
    return schema_errors(document, "V1Job", "Job")


def load(path):
    with open(path) as f:
        documents = [d for d in yaml.safe_load_all(f) if d is not None]
    assert len(documents) == 1, f"{path}: one Job per file"
    return documents[0]


def test_the_validator_is_generated_from_the_job_api():
    assert kubernetes.__version__.split(".")[0] == "22", kubernetes.__version__  # Kubernetes 1.22's API
    assert "completionMode" in k8s_models.V1JobSpec.attribute_map.values()


def test_the_validator_catches_wrong_names_types_and_missing_fields():
    job = load(os.path.join(REPO, "deploy", "k8s", "sweep-job.yaml"))
    broken = copy.deepcopy(job)
    broken["spec"]["completion"] = 4                                     # a misspelt field
    broken["spec"]["parallelism"] = "4"                                  # a string for an integer
    broken["spec"]["template"]["spec"]["containers"][0]["env"] = {"A": "1"}  # a map for a list
    del broken["spec"]["template"]["spec"]["containers"][0]["name"]      # a required field
    broken["spec"]["template"]["spec"]["containers"][0]["volumeMounts"][0]["mountpath"] = "/r"
    errors = "\n".join(manifest_errors(broken))
    assert "Job.spec.completion: no such field in V1JobSpec" in errors, errors
    assert "Job.spec.parallelism: expected an integer, got '4'" in errors, errors
    assert "Job.spec.template.spec.containers[0].env: expected a list" in errors, errors
    assert "Invalid value for `name`, must not be `None`" in errors, errors
    assert "volumeMounts[0].mountpath: no such field in V1VolumeMount" in errors, errors
    assert manifest_errors({"apiVersion": "batch/v1", "kind": "CronJob"})


@pytest.mark.parametrize("path", MANIFESTS, ids=os.path.basename)
def test_each_manifest_fits_the_job_api(path):
    assert manifest_errors(load(path)) == []


def test_the_sweep_job_runs_one_slice_per_index_and_the_merge_reads_the_same_volume():
    job = load(os.path.join(REPO, "deploy", "k8s", "sweep-job.yaml"))
    merge = load(os.path.join(REPO, "deploy", "k8s", "sweep-merge.yaml"))
    spec = job["spec"]
    assert spec["completionMode"] == "Indexed"  # JOB_COMPLETION_INDEX exists only in Indexed Jobs
    container = spec["template"]["spec"]["containers"][0]
    env = {e["name"]: e["value"] for e in container["env"]}
    assert spec["completions"] == spec["parallelism"] == int(env["SWEEP_SLICES"])
    command = " ".join(container["command"] + container["args"])
    assert '--slice "${JOB_COMPLETION_INDEX}/${SWEEP_SLICES}"' in command
    assert '--out "/results/slice-${JOB_COMPLETION_INDEX}"' in command
    for pod in (spec["template"]["spec"], merge["spec"]["template"]["spec"]):
        assert pod["restartPolicy"] in ("Never", "OnFailure")  # a Job's pods may not use Always
    claim = lambda j: {v["persistentVolumeClaim"]["claimName"] for v in j["spec"]["template"]["spec"]["volumes"]
                       if "persistentVolumeClaim" in v}
    assert claim(job) == claim(merge) == {"sltune-sweep"}
    assert "sltune sweep merge /results/slice-*" in " ".join(merge["spec"]["template"]["spec"]["containers"][0]["args"])


def test_a_non_root_pod_names_a_numeric_user_when_the_image_names_its_user_by_name():
    # The kubelet refuses runAsNonRoot for an image whose USER is a name it cannot resolve
    # ("image has non-numeric user ... cannot verify user is non-root") unless runAsUser is set.
    with open(DOCKERFILE) as f:
        users = re.findall(r"^USER\s+(\S+)", f.read(), re.M)
    image_user = users[-1] if users else "0"
    for path in MANIFESTS:
        pod = load(path)["spec"]["template"]["spec"]
        for container in pod["containers"]:
            context = {**pod.get("securityContext", {}), **container.get("securityContext", {})}
            if context.get("runAsNonRoot") and not image_user.isdigit():
                assert isinstance(context.get("runAsUser"), int) and context["runAsUser"] > 0, (path, context)
