"""Exit statuses of every ``ndfield`` command, for scripts that run them.

=====  ===================================================================
code   meaning
=====  ===================================================================
0      everything asked for was done
1      nothing was done: an error (bad input, missing file), named on stderr
2      the command line itself is wrong (unknown option, bad value)
3      done, with problems in some files: each is named on stderr, the rest
       of the work is complete and kept
130    interrupted (Ctrl-C); everything already written is complete
141    stdout was closed by its reader (``ndfield info *.hdr | head``), as for
       other Unix tools killed by SIGPIPE (128 + 13); nothing is printed
=====  ===================================================================
"""

from __future__ import annotations

__all__ = ["OK", "FAILED", "USAGE", "PROBLEMS", "INTERRUPTED", "BROKEN_PIPE"]

OK = 0
FAILED = 1
USAGE = 2
PROBLEMS = 3
INTERRUPTED = 130
BROKEN_PIPE = 141
