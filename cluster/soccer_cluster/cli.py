"""The command line: `soccer-cluster sweep ...` and `soccer-cluster fleet ...` (Ray is imported
only when a command runs, so `--help` works without it)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import List, Optional


def default_repo() -> str:
    """$SOCCER_REPO, else the repository this package sits in when it runs from its checkout
    (`pip install -e`), else the current folder when it is the repository: after `pip install
    ./cluster` the package's own folder is in site-packages, far from scripts/ and configs/."""
    if os.environ.get("SOCCER_REPO"):
        return os.environ["SOCCER_REPO"]
    for d in (Path(__file__).resolve().parents[2], Path.cwd()):
        if (d / "scripts" / "replicate.sh").is_file():
            return str(d)
    return str(Path.cwd())


def default_bin_dir() -> str:
    return os.environ.get("SOCCER_BIN_DIR") or str(Path(default_repo()) / "target" / "release")


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="soccer-cluster",
        description="Trainer sweeps and env-server fleets on a Ray cluster (docs/cluster.md).",
    )
    sub = p.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--address", default=None,
                        help="the Ray cluster to join (host:port of its head, or 'auto'); "
                             "default: a Ray instance on this machine")
    common.add_argument("--bin-dir", default=default_bin_dir(),
                        help="folder of the trainer, eval and env_server binaries, on a path "
                             "every node sees (default $SOCCER_BIN_DIR or target/release)")

    s = sub.add_parser("sweep", parents=[common],
                       help="configs × seeds as Ray tasks, then each seed's tables and the "
                            "cross-seed aggregation")
    s.add_argument("--configs", nargs="+", required=True, metavar="TOML",
                   help="trainer presets, e.g. configs/replication/*.toml (a run is named by "
                        "its file's stem)")
    s.add_argument("--seeds", default="0,1,2", help="seeds: '0,1,2' or '0-2' (default 0,1,2)")
    s.add_argument("--storage", required=True,
                   help="shared folder every node mounts: runs go to STORAGE/<run>/seed<k>")
    s.add_argument("--windows", type=int, default=None,
                   help="override every run's training windows (a short sweep)")
    s.add_argument("--smoke", action="store_true",
                   help="the evaluation at smoke size (scripts/replicate.sh --smoke)")
    s.add_argument("--tables", choices=["auto", "yes", "no"], default="auto",
                   help="run each seed's curves, tables and matches and the aggregation "
                        "(auto: when the five replication runs are in the grid)")
    s.add_argument("--repo", default=default_repo(),
                   help="the repository's folder on the nodes (its scripts/replicate.sh)")
    s.add_argument("--cpus-per-run", type=float, default=2.0,
                   help="Ray CPUs a run takes (default 2: the trainer uses two threads)")
    s.add_argument("--max-retries", type=int, default=3,
                   help="times Ray retries a run lost with its node (default 3)")
    s.add_argument("--progress-every", type=float, default=30.0,
                   help="seconds between progress lines (default 30)")

    t = sub.add_parser("token",
                       help="the cluster's Ray token: drawn once into its file if there is none, "
                            "and the file's path printed (docs/cluster.md, \"Token\")")
    t.add_argument("--file", default=None,
                   help="the token file (default $RAY_AUTH_TOKEN_PATH, else ~/.ray/auth_token)")
    t.add_argument("--secret", default=None, metavar="NAME",
                   help="print a Kubernetes Secret NAME holding the token instead (for "
                        "deploy/kubernetes/: soccer-cluster token --secret soccer-ray-token | "
                        "kubectl apply -f -)")
    t.add_argument("--namespace", default=None, help="the Secret's namespace")

    f = sub.add_parser("fleet", parents=[common],
                       help="env servers as Ray actors and one trainer run with its worlds on them")
    f.add_argument("--config", required=True, metavar="TOML", help="the trainer's preset")
    f.add_argument("--seed", type=int, default=0, help="the run's seed (default 0)")
    f.add_argument("--out", required=True, help="the run's folder, on shared storage")
    f.add_argument("--windows", type=int, default=None, help="override the preset's windows")
    f.add_argument("--servers", type=int, default=2, help="env servers (default 2)")
    f.add_argument("--server-cpus", type=float, default=1.0,
                   help="Ray CPUs an env server takes (default 1)")
    f.add_argument("--server-resource", default=None,
                   help="a custom Ray resource the servers' nodes have (places the fleet)")
    f.add_argument("--port", type=int, default=0,
                   help="first server port (the k-th server takes PORT+k); default: free ports")
    f.add_argument("--snapshot-key", default=None,
                   help="key file shared by every server (default: drawn into the run's "
                        "fleet folder)")
    f.add_argument("--trainer-cpus", type=float, default=2.0,
                   help="Ray CPUs the trainer takes (default 2)")
    f.add_argument("--trainer-gpus", type=float, default=0.0,
                   help="Ray GPUs the trainer takes (a GPU node, with a CUDA build)")
    f.add_argument("--trainer-resource", default=None,
                   help="a custom Ray resource the learner node has (places the trainer)")
    f.add_argument("--health-every", type=float, default=1.0,
                   help="seconds between health checks (default 1)")
    f.add_argument("--grace", type=float, default=30.0,
                   help="seconds a server may fail its health checks in a row before the "
                        "trainer is ended and resumed (default 30; a check that is late once "
                        "and then answers again is forgotten)")
    f.add_argument("--ray-timeout", type=float, default=300.0,
                   help="seconds any wait on Ray or on a server's start may take before the "
                        "fleet ends with what it waited for (default 300)")
    f.add_argument("--max-restarts", type=int, default=5,
                   help="times the trainer is resumed after a failure (default 5)")
    return p


def connect(address: Optional[str]) -> None:
    """ray.init on `address`; a failure (no cluster there, no or another token) ends the command
    with Ray's own message."""
    import ray

    try:
        ray.init(address=address, log_to_driver=False)
    except Exception as e:  # Ray's ConnectionError, AuthenticationError, ...
        raise SystemExit(f"soccer-cluster: joining the Ray cluster at {address or 'this machine'} "
                         f"failed: {type(e).__name__}: {e}") from None


def token(args) -> int:
    from . import auth

    path = auth.token_path(args.file)
    drew = auth.ensure_token(path)
    if args.secret:
        print(auth.secret_manifest(args.secret, path.read_text().strip(), args.namespace), end="")
    else:
        print(path)
    print(f"soccer-cluster: {'drew a new token into' if drew else 'the token is'} {path}; every "
          "node and driver of the cluster needs the same one (copy it to ~/.ray/auth_token there, "
          "or set RAY_AUTH_TOKEN_PATH to it)", file=sys.stderr)
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.command == "token":
            return token(args)
        if args.command == "sweep":
            from . import sweep

            return sweep.run(args)
        from . import fleet

        return fleet.run(args)
    except ValueError as e:  # a bad argument, named
        print(f"soccer-cluster: {e}", file=sys.stderr)
        return 2
