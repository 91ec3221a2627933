"""A process that has imported the command line once and forks a child per `python -m <module> ...`
the tests run (tests/helpers.py `run_cli`): each child is a fresh process from that point, with its
own cwd, environment, argv, stdout and stderr files and exit code, and it exits as the interpreter
does (threads joined, atexit handlers run), without paying the seconds of importing torch again.

Protocol, one JSON line a command on stdin: {"module", "argv", "cwd", "env", "stdout", "stderr"};
the server answers `<pid>` when the child starts and `<pid> <exit code>` when it has ended (a signal
is its negative number, as subprocess reports it).
"""
import json
import os
import runpy
import sys
import warnings


def serve() -> dict:
    """Fork a child per request; the child returns from here with its request, the server never does."""
    for line in sys.stdin:
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            return request
        print(pid, flush=True)
        _, status = os.waitpid(pid, 0)
        print(pid, os.waitstatus_to_exitcode(status), flush=True)
    sys.exit(0)


def become(request: dict) -> None:
    """Turn this child into `python -m <module> <argv>` run in `cwd` with `env`."""
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    for fd, opened in ((0, os.open(os.devnull, os.O_RDONLY)),
                       (1, os.open(request["stdout"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)),
                       (2, os.open(request["stderr"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644))):
        os.dup2(opened, fd)  # the server's pipes leave this child with its stdin and stdout
        os.close(opened)
    sys.path[0] = os.getcwd()  # as `python -m` puts its cwd first
    # A module the server imported already (framework.checkpoint is): runpy says so; a fresh process would not.
    warnings.filterwarnings("ignore", "'.*' found in sys.modules after import of package", RuntimeWarning)
    sys.argv = [request["module"], *request["argv"]]
    runpy.run_module(request["module"], run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    sys.path[0] = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # the repository, not tests/
    import framework.cli  # noqa: F401  (the import every child shares)
    import torch._dynamo  # noqa: F401  (what the first optimizer imports: seconds a training child would pay)
    from framework import config
    from framework.envs import dmc
    dmc.dmc_tasks()  # dm_control.suite, imported as the framework imports it (a second more)
    # and the compositions most test commands share (framework.config keeps them while the files are unchanged)
    config.compose_all([[], ["env=cartpole_swingup", "algo=decqn"], ["env=cartpole_swingup", "algo=dac_ac"]])

    become(serve())
