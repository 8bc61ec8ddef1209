"""meshcat's viewer server, bound to 127.0.0.1 only: ``python -m mjdob.viz.meshcat_server``.

meshcat-python 0.3.2 binds its ZMQ socket to 127.0.0.1 but lets tornado serve the web page
on every interface (``app.listen(port)`` with no address). This runs the same bridge with
the web server on the loopback interface too, and prints the same two lines
(``zmq_url=...``, ``web_url=...``) that :func:`start` reads.
"""
from __future__ import annotations

import os
import subprocess
import sys

HOST = "127.0.0.1"


def _bridge_class():
    from meshcat.servers import zmqserver

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            app = super().make_app()
            listen = app.listen
            app.listen = lambda port, **kw: listen(port, address=HOST, **kw)
            return app

        def handle_zmq(self, frames):
            # "clients": how many pages are connected, answered at once. meshcat's own
            # "wait" answers later from a callback on the raw socket, after which the
            # ZMQ stream stops seeing requests (the next command never gets its reply).
            if frames[0] == b"clients":
                self.zmq_socket.send(str(len(self.websocket_pool)).encode())
            else:
                super().handle_zmq(frames)

    return LoopbackBridge


def main() -> None:
    import tornado.ioloop
    parent = os.getppid()
    bridge = _bridge_class()(host=HOST)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def orphaned() -> None:
        # our parent died without stopping us (SIGKILL, crash): stop too
        if os.getppid() != parent:
            bridge.ioloop.stop()

    tornado.ioloop.PeriodicCallback(orphaned, 500).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


def clients(window) -> int:
    """Number of pages connected to the server behind ``window`` (a ``ViewerWindow``)."""
    window.zmq_socket.send(b"clients")
    return int(window.zmq_socket.recv().decode())


def start(timeout: float = 30.0) -> tuple[subprocess.Popen, str, str]:
    """Start the server as a subprocess in its own session; (process, zmq_url, web_url).

    The caller owns the process and must stop it (see :class:`mjdob.viz.view.LiveServer`).
    """
    import selectors
    import time
    # unbuffered, so select() sees every line that is not yet read
    proc = subprocess.Popen([sys.executable, "-u", "-m", "mjdob.viz.meshcat_server"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, bufsize=0,
                            env=dict(os.environ), start_new_session=True)
    urls: dict[str, str] = {}
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    try:
        while len(urls) < 2:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the meshcat server did not start "
                                   f"(exit code {proc.poll()})")
            if not sel.select(timeout=0.5):
                continue
            line = proc.stdout.readline().decode("utf-8", "replace").strip()
            key, _, value = line.partition("=")
            if key in ("zmq_url", "web_url"):
                urls[key] = value
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        sel.close()
    return proc, urls["zmq_url"], urls["web_url"]


if __name__ == "__main__":
    main()
