"""Run one command as a task on a Dask cluster and wait for it: how ``make results`` sends its
blocks (each ``train.py -m`` sweep and each block script) to ``CLUSTER=tcp://host:port``.

    python scripts/cluster_task.py ADDRESS -- COMMAND [ARG ...]

The command runs on a worker in this folder (the project checkout, which the workers must see at
the same path: a shared file system, as on a SLURM cluster) with this process's environment; its
exit status, standard output and standard error come back here once it ends.  Nothing of the
command is changed, so a block run this way writes what it writes on one machine (results equal:
``tests/test_cluster.py``).  The first line names the cluster (``gearnet.utils.cluster``); an
unreachable scheduler is one line naming the address, exit status 2.
"""

from __future__ import annotations

import os
import subprocess
import sys


def run_command(job: tuple[list[str], str, dict[str, str]]) -> tuple[int, str, str]:
    """Run ``command`` in ``cwd`` with ``env``; ``(exit status, stdout, stderr)``."""
    command, cwd, env = job
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    return done.returncode, done.stdout, done.stderr


def main(argv: list[str] | None = None) -> int:
    """The command line (module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 3 or argv[1] != "--":
        print("usage: cluster_task.py ADDRESS -- COMMAND [ARG ...]", file=sys.stderr)
        return 2
    from gearnet.utils.cluster import ClusterError, ClusterSettings, task_executor

    try:
        settings = ClusterSettings.from_mapping({"address": argv[0]})
        with task_executor(settings, n_tasks=1, announce=lambda line: print(line, file=sys.stderr)) as ex:
            status, out, err = next(iter(ex.map(run_command, [(argv[2:], os.getcwd(), dict(os.environ))])))
    except (ClusterError, ValueError) as exc:
        print(f"cluster_task: error: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(out)
    sys.stderr.write(err)
    return status


if __name__ == "__main__":
    sys.exit(main())
