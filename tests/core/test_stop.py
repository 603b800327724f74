"""The stop flag: a one-way switch that keeps the first reason."""

import threading

from torchiso.core.stop import StopFlag


def test_the_first_request_is_kept():
    flag = StopFlag()
    assert not flag.requested and flag.reason is None
    flag.request("SIGTERM")
    flag.request("SIGINT")
    assert flag.requested and flag.reason == "SIGTERM"
    assert "SIGTERM" in repr(flag)


def test_a_request_from_another_thread_is_seen():
    flag = StopFlag()
    t = threading.Thread(target=flag.request, args=("from a thread",))
    t.start()
    t.join()
    assert flag.requested and flag.reason == "from a thread"
