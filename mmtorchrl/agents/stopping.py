"""Ctrl-C and SIGTERM during training: stop after the batch in progress, with last.pt saved."""
from __future__ import annotations

import signal
import sys
import threading


class StopRequests:
    """While training runs in the main thread, the first Ctrl-C (SIGINT) or SIGTERM (a cluster's
    pre-emption notice) calls `trainer.request_stop(signum)`: the trainer stops at the end of the
    current batch and saves last.pt; a second Ctrl-C aborts at once. The previous handlers come back
    afterwards."""

    def __init__(self, trainer):
        self.trainer = trainer

    def _handler(self, signum, frame):
        if self.trainer.interrupted and signum == signal.SIGINT:
            raise KeyboardInterrupt
        print(f"\n{signal.Signals(signum).name}: stopping after this batch and saving checkpoints/last.pt "
              "(Ctrl-C again to abort without saving)", file=sys.stderr)
        self.trainer.request_stop(signum)

    def iterate(self, batches):
        """`batches`, with the handlers installed while they are drawn and used."""
        if threading.current_thread() is not threading.main_thread():
            yield from batches
            return
        sigs = (signal.SIGINT, signal.SIGTERM)
        previous = {s: signal.signal(s, self._handler) for s in sigs}
        try:
            yield from batches
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
