"""``python -m vlmplan.viz.meshcat_server``: meshcat's server with its web page on loopback only.

meshcat's own server binds its zmq socket to 127.0.0.1 but serves the viewer page (tornado's
``Application.listen(port)``) on every interface, so anyone on the network could open the scene
and its websocket. This runs the same server with the page bound to the bridge's host
(127.0.0.1) too. :class:`vlmplan.viz.meshcat_scene.Viewer` starts it.
"""

from __future__ import annotations

import functools


def main() -> None:
    from meshcat.servers import zmqserver

    make_app = zmqserver.ZMQWebSocketBridge.make_app

    def loopback_app(self):
        app = make_app(self)
        app.listen = functools.partial(app.listen, address=self.host)  # 127.0.0.1, not every interface
        return app

    zmqserver.ZMQWebSocketBridge.make_app = loopback_app
    zmqserver.main()


if __name__ == "__main__":  # pragma: no cover
    main()
