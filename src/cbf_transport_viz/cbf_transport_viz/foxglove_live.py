"""Live viewing in Foxglove without a ROS bridge: a Foxglove WebSocket server (``foxglove-sdk``)
on 127.0.0.1 that serves the visualiser's ``/viz/markers`` and ``/viz/separations`` (no rclpy).

Each channel carries the topic's CDR bytes (message encoding ``cdr``) with its ``ros2msg``
schema, the definition text a bag stores (rosbags' typestore), so the Foxglove app decodes them
as it decodes a recorded bag and ``docs/foxglove_layout.json`` works live too. Messages are
logged with the wall-clock time (what the layout's plots use: the receive time). The server
binds the loopback address only and uses none of the SDK's remote-access gateway; a viewer on
another machine reaches it through an SSH tunnel (``ssh -L 8765:127.0.0.1:8765 host``).
"""

from __future__ import annotations

import time

from cbf_transport_common import topics as T

HOST = '127.0.0.1'


def ros2msg_schema(msgtype: str):
    """The ``foxglove.Schema`` of a ROS 2 message type (``pkg/msg/Name``): its ``ros2msg``
    definition with every nested type, as a bag stores it."""
    import foxglove  # noqa: PLC0415

    from cbf_transport_recording.bag import make_typestore  # noqa: PLC0415
    text, _ = make_typestore().generate_msgdef(msgtype, ros_version=2)
    return foxglove.Schema(name=msgtype, encoding='ros2msg', data=text.encode())


class FoxgloveLive:
    """The server and its channels, in a context of their own (nothing else logs to them).

    ``port`` 0 picks a free port (``self.port`` says which)."""

    def __init__(self, port: int):
        import foxglove  # noqa: PLC0415

        self.context = foxglove.Context()
        self.channels = {
            topic: foxglove.Channel(topic, schema=ros2msg_schema(msgtype), message_encoding='cdr',
                                    context=self.context)
            for topic, msgtype in T.viz_topics().items()}
        self.server = foxglove.start_server(name='cbf_transport visualiser', host=HOST, port=port,
                                            context=self.context)
        self.port = self.server.port

    def watched(self) -> bool:
        """Whether a connected client subscribes to any of the channels."""
        return any(c.has_sinks() for c in self.channels.values())

    def log(self, topic: str, data: bytes) -> None:
        """Send the wire bytes of one message of ``topic`` (one of ``topics.viz_topics``)."""
        self.channels[topic].log(data, log_time=time.time_ns())

    def close(self) -> None:
        self.server.stop()
        for c in self.channels.values():
            c.close()
