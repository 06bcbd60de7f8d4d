"""Output files written whole or not at all, for the plotting scripts.

A figure is drawn into a temporary file beside its target, synced to disk and
renamed over the target only when complete: an interrupt, a full disk or an
error leaves the previous file as it was and no partial one. A target that
exists and is not a regular file (a device node such as /dev/full, a
directory, a FIFO) is refused rather than replaced."""
import contextlib
import os
import stat
import sys
import tempfile


class OutputError(Exception):
    """A target the scripts will not write; the message names it and why."""


def _check_target(path):
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"'{path}' exists and is not a regular file; refusing to replace it")


@contextlib.contextmanager
def replaced(path):
    """Yields a temporary path beside `path`; renames it over `path` when the
    block ends without an error, removes it otherwise."""
    _check_target(path)
    directory = os.path.dirname(os.path.abspath(path))
    name = os.path.basename(path)
    # The target's extension kept last: ffmpeg picks its container by it.
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=os.path.splitext(name)[1], dir=directory)
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary new file, not mkstemp's 0600
        os.replace(tmp, path)
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def save_figure(fig, path, **kwargs):
    """fig.savefig(path, **kwargs), whole or not at all; the format is the
    extension's (PNG without one)."""
    ext = os.path.splitext(path)[1].lstrip(".").lower()
    kwargs.setdefault("format", ext or "png")
    with replaced(path) as tmp:
        fig.savefig(tmp, **kwargs)


def run_main(main, prog):
    """main()'s exit status; a refused target exits 2, a write that failed
    (a full disk, no permission) 1, each with one line on stderr."""
    try:
        return main()
    except OutputError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 1
