"""The window of a random-words counting example, bounded in rows (shared by the EVT 3.0 tests).

Random TIME_HIGH words jump up to 16.7 s, which at a 1 us window is 16.7 M count rows per kernel:
hundreds of MB allocated and page-faulted per example. Such an example is counted at the smallest
multiple of its window that keeps the counts within MAX_ROWS rows; short spans keep their window.
"""

#: Windows a random-words example counts at most.
MAX_ROWS = 1 << 16


def bounded_window(t_start, t_end, window):
    """``window``, or its smallest multiple that counts [t_start, t_end] us in MAX_ROWS rows or fewer."""
    rows = (int(t_end) - int(t_start)) // window + 1
    return window * -(-rows // MAX_ROWS)
