"""A command run with its stderr on a real pseudo-terminal (100 columns), as the user sees it."""

import fcntl
import os
import pty
import struct
import subprocess
import termios
from guards import HANG


def stderr_on_a_terminal(cmd, **run) -> tuple[int, str]:
    """(exit status, everything the command wrote to its terminal stderr)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=slave, timeout=HANG, **run)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return r.returncode, b"".join(chunks).decode(errors="replace")
