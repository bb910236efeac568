"""The `flexarm` command line run in the test's own process (flexarm.cli.main): the same
exit status, stdout and stderr as the installed command, without a Python start-up (about
10 s under the HIL VM's TCG), for tests that run many commands."""
import contextlib
import io
import subprocess


def in_process(*args):
    """Run `flexarm ARGS...`; returns a CompletedProcess (returncode, stdout, stderr)."""
    from flexarm.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main([str(a) for a in args])
        except SystemExit as exc:       # argparse: usage errors, --help
            status = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(["flexarm", *map(str, args)], status, out.getvalue(), err.getvalue())
