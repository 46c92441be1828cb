"""deploy/kubernetes/ against the real thing: every command, flag, path and port the manifests
and the Dockerfile name is checked against the binaries' `--help`, the package's command line
and the repository, and every flag the package passes to the binaries against their `--help`,
so that none can drift. Needs no Ray and no cluster (the main suite runs it)."""

from __future__ import annotations

import glob
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy" / "kubernetes"
BIN_DIR = Path(os.environ.get("SOCCER_BIN_DIR", REPO / "target" / "debug"))
IMAGE_ROOT = "/opt/soccer"
BINARIES = ("trainer", "env_server", "eval")


def docs(name: str):
    return [d for d in yaml.safe_load_all((DEPLOY / name).read_text()) if d]


def help_text(*cmd: str) -> str:
    r = subprocess.run(list(cmd) + ["--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, f"{' '.join(cmd)} --help failed: {r.stderr}"
    return r.stdout


def cli_help(sub: str) -> str:
    return help_text(sys.executable, "-m", "soccer_cluster", sub)


def binary(name: str) -> str:
    p = BIN_DIR / name
    if not p.is_file():
        pytest.skip(f"{p} not built (SOCCER_BIN_DIR)")
    return str(p)


def flags_of(help_out: str) -> set:
    return set(re.findall(r"(--[a-z][a-z0-9-]*)", help_out))


def entrypoints():
    for name in ("rayjob-sweep.yaml", "rayjob-fleet.yaml"):
        for d in docs(name):
            assert d["apiVersion"] == "ray.io/v1" and d["kind"] == "RayJob", name
            yield name, d, shlex.split(d["spec"]["entrypoint"])


def options(argv):
    """--flag value pairs of an argv (a flag followed by another flag, or last, is a switch)."""
    out, i = {}, 0
    while i < len(argv):
        a = argv[i]
        if a.startswith("--"):
            vals = []
            while i + 1 < len(argv) and not argv[i + 1].startswith("--"):
                vals.append(argv[i + 1])
                i += 1
            out[a] = vals
        i += 1
    return out


def in_repo(path: str) -> str:
    assert path.startswith(IMAGE_ROOT + "/"), f"{path} is not under {IMAGE_ROOT}"
    return str(REPO / path[len(IMAGE_ROOT) + 1:])


def test_every_rayjob_command_and_flag_is_the_packages():
    seen = set()
    for name, _, argv in entrypoints():
        assert argv[0] == "soccer-cluster", f"{name}: {argv[0]}"
        sub = argv[1]
        assert sub in ("sweep", "fleet"), f"{name}: no command {sub}"
        known = flags_of(cli_help(sub))
        for flag in options(argv[2:]):
            assert flag in known, f"{name}: soccer-cluster {sub} has no {flag}"
        seen.add(sub)
    assert seen == {"sweep", "fleet"}


def test_every_path_a_rayjob_names_is_in_the_image():
    copied = dockerfile_copies()
    for name, _, argv in entrypoints():
        opts = options(argv[2:])
        for flag in ("--configs", "--config"):
            for v in opts.get(flag, []):
                assert glob.glob(in_repo(v)), f"{name}: {flag} {v} matches no file of the repo"
                assert any(v.startswith(dst) for dst in copied), f"{name}: {v} is not copied in"
        for v in opts.get("--repo", []):
            assert (Path(in_repo(v + "/scripts/replicate.sh"))).is_file()
        for v in opts.get("--bin-dir", []):
            for b in BINARIES:
                assert f"{v}/{b}" in copied.get(f"{v}/", []), f"{name}: the image has no {v}/{b}"


def dockerfile_copies():
    """Destination folder -> what the Dockerfile copies there (binaries by full path)."""
    text = (DEPLOY / "Dockerfile").read_text()
    out = {}
    for line in text.splitlines():
        parts = line.split()
        if not parts or parts[0] != "COPY":
            continue
        srcs = [p for p in parts[1:-1] if not p.startswith("--")]
        dst = parts[-1]
        if dst.endswith("/"):
            out[dst] = [dst + Path(s).name for s in srcs]
        else:
            out[dst + "/"] = [dst]
            assert (REPO / srcs[0]).exists(), f"Dockerfile copies {srcs[0]}, not in the repo"
    return out


def test_the_dockerfile_builds_and_copies_the_three_binaries():
    text = (DEPLOY / "Dockerfile").read_text()
    built = set(re.findall(r"--bin (\w+)", text))
    assert built == set(BINARIES)
    copied = dockerfile_copies()["/opt/soccer/bin/"]
    assert sorted(Path(c).name for c in copied) == sorted(BINARIES)
    for b in BINARIES:
        assert "Usage" in help_text(binary(b))
    ray_version = re.search(r"(?m)^ARG RAY_IMAGE=rayproject/ray:([0-9.]+)-py", text).group(1)
    (cluster,) = docs("raycluster.yaml")
    assert cluster["spec"]["rayVersion"] == ray_version
    lo, hi = re.search(r'"ray>=([0-9.]+),<([0-9.]+)"',
                       (REPO / "cluster" / "pyproject.toml").read_text()).groups()
    v = tuple(map(int, ray_version.split(".")))
    assert tuple(map(int, lo.split("."))) <= v < tuple(map(int, hi.split("."))), (
        f"the image's Ray {ray_version} is outside the package's tested range {lo} to {hi}")


def worker_groups():
    (cluster,) = docs("raycluster.yaml")
    assert cluster["kind"] == "RayCluster"
    return {g["groupName"]: g for g in cluster["spec"]["workerGroupSpecs"]}


def group_resources(group) -> dict:
    import json

    raw = group["rayStartParams"].get("resources", "{}")
    return json.loads(json.loads(raw) if raw.startswith('"') else raw)


def test_the_fleets_resources_and_port_are_the_clusters():
    groups = worker_groups()
    fleet = [argv for _, _, argv in entrypoints() if argv[1] == "fleet"]
    assert fleet
    for argv in fleet:
        opts = options(argv[2:])
        for flag in ("--server-resource", "--trainer-resource"):
            (res,) = opts[flag]
            assert any(res in group_resources(g) for g in groups.values()), f"no group has {res}"
        (port,) = opts["--port"]
        (n,) = opts["--servers"]
        server_groups = [g for g in groups.values()
                         if opts["--server-resource"][0] in group_resources(g)]
        assert server_groups
        for g in server_groups:
            # the k-th server binds --port + k, and several may share one pod: every one declared
            ports = sorted(p["containerPort"] for c in g["template"]["spec"]["containers"]
                           for p in c.get("ports", []) if p.get("name", "").startswith("env-server"))
            want = list(range(int(port), int(port) + int(n)))
            assert ports == want, f"{g['groupName']}: env-server ports {ports}, the fleet binds {want}"
    # env_server's own default port is the one the manifests declare
    default = re.search(r"\[default: [0-9.]+:(\d+)\]", help_text(binary("env_server"))).group(1)
    assert int(default) == 50051


def test_every_pod_mounts_the_shared_storage():
    (pvc,) = docs("storage.yaml")
    assert "ReadWriteMany" in pvc["spec"]["accessModes"]
    # a class named (a cluster's default is usually single-writer: the claim stays Pending)
    assert pvc["spec"].get("storageClassName"), "storage.yaml names no storage class"
    (cluster,) = docs("raycluster.yaml")
    templates = [cluster["spec"]["headGroupSpec"]["template"]] + [
        g["template"] for g in cluster["spec"]["workerGroupSpecs"]]
    for t in templates:
        vols = {v["name"]: v for v in t["spec"]["volumes"]}
        assert vols["storage"]["persistentVolumeClaim"]["claimName"] == pvc["metadata"]["name"]
        for c in t["spec"]["containers"]:
            assert {"name": "storage", "mountPath": "/storage"} in c["volumeMounts"]
    for name, _, argv in entrypoints():
        for flag in ("--storage", "--out"):
            for v in options(argv[2:]).get(flag, []):
                assert v.startswith("/storage/"), f"{name}: {flag} {v} is not on the shared storage"


def test_the_flags_the_package_passes_are_the_binaries():
    """What soccer_cluster runs (runs.train_command, fleet.EnvServer, sweep's aggregate)."""
    from soccer_cluster import fleet, runs

    train = flags_of(help_text(binary("trainer"), "train"))
    spec = runs.RunSpec("r", "c.toml", 0, "/nonexistent/out", windows=10)
    for flag in [a for a in runs.train_command("trainer", spec, ["h:1"]) if a.startswith("--")]:
        assert flag in train, f"trainer train has no {flag}"
    assert "--resume" in train
    server = flags_of(help_text(binary("env_server")))
    src = Path(fleet.__file__).read_text()
    for flag in set(re.findall(r'"(--[a-z-]+)"', src.split("def _start")[1].split("def address")[0])):
        assert flag in server, f"env_server has no {flag}"
    assert "--out" in flags_of(help_text(binary("eval"), "aggregate"))


def all_containers():
    """(where, container) of every pod the manifests make: the RayCluster's groups and the
    RayJobs' submitters."""
    (cluster,) = docs("raycluster.yaml")
    templates = [("head", cluster["spec"]["headGroupSpec"]["template"])] + [
        (g["groupName"], g["template"]) for g in cluster["spec"]["workerGroupSpecs"]]
    for name, d, _ in entrypoints():
        templates.append((name, d["spec"]["submitterPodTemplate"]))
    for where, t in templates:
        for c in t["spec"]["containers"]:
            yield where, c


def test_every_pod_has_the_clusters_ray_token_from_the_secret_the_package_makes():
    from soccer_cluster import auth

    secret = yaml.safe_load(auth.secret_manifest("soccer-ray-token", "x" * 64))
    assert secret["kind"] == "Secret" and secret["stringData"] == {"auth_token": "x" * 64}
    seen = 0
    for where, c in all_containers():
        env = {e["name"]: e for e in c.get("env", [])}
        assert env.get("RAY_AUTH_MODE", {}).get("value") == "token", f"{where}: RAY_AUTH_MODE"
        ref = env["RAY_AUTH_TOKEN"]["valueFrom"]["secretKeyRef"]
        assert ref == {"name": secret["metadata"]["name"], "key": "auth_token"}, f"{where}: {ref}"
        seen += 1
    assert seen >= 5


def test_the_token_command_draws_one_token_and_keeps_it(tmp_path):
    path = tmp_path / "ray" / "auth_token"
    r = subprocess.run([sys.executable, "-m", "soccer_cluster", "token", "--file", str(path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(path) and "drew a new token" in r.stderr
    token = path.read_text()
    assert re.fullmatch(r"[0-9a-f]{64}", token) and (path.stat().st_mode & 0o777) == 0o600
    r = subprocess.run([sys.executable, "-m", "soccer_cluster", "token", "--file", str(path),
                        "--secret", "s"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and yaml.safe_load(r.stdout)["stringData"]["auth_token"] == token
    path.write_text("")
    r = subprocess.run([sys.executable, "-m", "soccer_cluster", "token", "--file", str(path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "is empty" in r.stderr


def pod_templates():
    (cluster,) = docs("raycluster.yaml")
    yield "head", cluster["spec"]["headGroupSpec"]["template"]
    for g in cluster["spec"]["workerGroupSpecs"]:
        yield g["groupName"], g["template"]


def test_every_pod_runs_as_the_images_user_with_the_volume_writable_to_it():
    for where, t in pod_templates():
        sc = t["spec"]["securityContext"]
        assert sc["runAsUser"] == 1000 and sc["runAsNonRoot"] is True, where
        assert sc["fsGroup"] == sc["runAsGroup"], f"{where}: the volume's group is not the user's"
        for c in t["spec"]["containers"]:
            csc = c["securityContext"]
            assert csc["allowPrivilegeEscalation"] is False and csc["capabilities"]["drop"] == ["ALL"]


def test_the_gpu_learner_group_asks_for_its_gpu_and_runs_the_cuda_image():
    groups = worker_groups()
    gpu = [g for g in groups.values() if g["rayStartParams"].get("num-gpus")]
    assert [g["groupName"] for g in gpu] == ["learner-gpu"]
    (g,) = gpu
    (c,) = g["template"]["spec"]["containers"]
    n = g["rayStartParams"]["num-gpus"]
    assert c["resources"]["limits"]["nvidia.com/gpu"] == n == c["resources"]["requests"]["nvidia.com/gpu"]
    assert c["image"].endswith("-cuda") and "learner_gpu" in group_resources(g)
    assert "CARGO_FEATURES=cuda" in (DEPLOY / "Dockerfile").read_text()
    # and the rest ask for none
    for other in groups.values():
        if other is not g:
            for c in other["template"]["spec"]["containers"]:
                assert "nvidia.com/gpu" not in c["resources"].get("limits", {})


def test_the_image_strips_its_binaries_caches_its_build_and_keeps_rays_pins():
    text = (DEPLOY / "Dockerfile").read_text()
    assert "CARGO_PROFILE_RELEASE_DEBUG=0" in text and "CARGO_PROFILE_RELEASE_STRIP=symbols" in text
    assert text.startswith("# syntax=docker/dockerfile:1")
    for cache in ("/usr/local/cargo/registry", "/src/target"):
        assert f"--mount=type=cache,target={cache}" in text
    assert re.search(r"pip list --format=freeze > (\S+).*\n.*pip install [^\n]*-c \1", text)
    # the bases are build arguments, so that a build pins them by digest
    assert re.search(r"(?m)^FROM \$\{RUST_IMAGE\} AS build$", text)
    assert re.search(r"(?m)^FROM \$\{RAY_IMAGE\}$", text)


def crd_schema(name: str) -> dict:
    import json

    return json.loads((DEPLOY / "crds" / f"{name}.v1.json").read_text())


def unknown_fields(doc, schema: dict, path: str = "") -> list:
    """Keys of `doc` its schema does not name (the API server prunes them, or refuses them under
    strict validation): a misspelt field is found, not silently dropped."""
    out = []
    if isinstance(doc, dict) and "properties" in schema:
        if schema.get("x-kubernetes-preserve-unknown-fields"):
            return out
        for k, v in doc.items():
            if k in schema["properties"]:
                out += unknown_fields(v, schema["properties"][k], f"{path}.{k}")
            elif not schema.get("additionalProperties"):
                out.append(f"{path}.{k}")
    elif isinstance(doc, dict) and isinstance(schema.get("additionalProperties"), dict):
        for k, v in doc.items():
            out += unknown_fields(v, schema["additionalProperties"], f"{path}.{k}")
    elif isinstance(doc, list) and "items" in schema:
        for i, v in enumerate(doc):
            out += unknown_fields(v, schema["items"], f"{path}[{i}]")
    return out


def test_the_manifests_validate_against_kuberays_crd_schemas():
    """deploy/kubernetes/crds/: the v1 openAPIV3Schema of KubeRay's RayCluster and RayJob CRDs
    (v1.7.0, as its source line says), which the API server checks a manifest against."""
    import jsonschema

    for file, crd in (("raycluster.yaml", "rayclusters"), ("rayjob-sweep.yaml", "rayjobs"),
                      ("rayjob-fleet.yaml", "rayjobs")):
        schema = crd_schema(crd)
        assert "kuberay v1.7.0" in schema["source"]
        for d in docs(file):
            assert d["kind"] == schema["kind"], file
            jsonschema.validate(d, schema["openAPIV3Schema"])
            top = {k: v for k, v in d.items() if k not in ("apiVersion", "kind", "metadata")}
            assert unknown_fields(top, schema["openAPIV3Schema"]) == [], file
    # the check can fail: a field of the wrong type is refused
    (bad,) = docs("raycluster.yaml")
    bad["spec"]["workerGroupSpecs"][0]["replicas"] = "four"
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, crd_schema("rayclusters")["openAPIV3Schema"])
    (typo,) = docs("raycluster.yaml")
    typo["spec"]["headGroupSpec"]["template"]["spec"]["securityContxt"] = {}
    assert unknown_fields(typo, crd_schema("rayclusters")["openAPIV3Schema"]) == [
        ".spec.headGroupSpec.template.spec.securityContxt"]
