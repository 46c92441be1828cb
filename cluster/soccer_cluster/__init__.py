"""Scale-out for the robot soccer trainer on Ray: `sweep` (a grid of trainer runs as Ray
tasks) and `fleet` (env servers as Ray actors serving one trainer run). docs/cluster.md."""

__version__ = "0.1.0"
