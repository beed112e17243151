"""A node's services and subscriptions served without an executor: one non-blocking take per call.

A real-time loop cannot afford an executor spin (80-200 us here, idle); an empty take costs 1.4 us
for a service and 3.6 us for a subscription. ``Poller.poll()`` takes from the next entity in turn
and dispatches what it got to the entity's callback, as rclpy's executors do, so service calls
(the node's own, parameters, lifecycle) are answered within (entities x the poll period) while the
loop keeps its pace. ``wait(timeout)`` blocks on an rcl wait set over all of them (no executor) and
dispatches what is ready: the idle loop of both nodes. A callback that raises is counted and logged,
never propagated: a running node does not die from a bad call, and a service call whose callback raised
is answered (success false and the reason, where the type has them) rather than left to time out.
"""

from __future__ import annotations

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.service import Service


class Poller:
    """Non-blocking dispatch over ``node``'s services and subscriptions: ``poll`` round-robin over all but
    ``exclude`` (entities the loop takes from itself), ``wait`` over all."""

    def __init__(self, node: Node, exclude: tuple = ()):
        self.node = node
        self.exclude = exclude
        self.errors = 0
        self.entities: list = []
        self._next = 0
        self.refresh()

    def close(self) -> None:
        """Release the wait sets while the context is alive (call before destroying the node): an rcl
        wait set finalised after its context was shut down is undefined behaviour."""
        for ws in (self._wait_set, self._one):
            ws.destroy_when_not_in_use()

    def refresh(self) -> None:
        """Pick up the entities the node has now (call after creating services or subscriptions)."""
        services, subscriptions = list(self.node.services), list(self.node.subscriptions)
        self.all = [*services, *subscriptions]
        self.entities = [e for e in self.all if not any(e is x for x in self.exclude)]
        self._next = 0
        if getattr(self, "_wait_set", None) is not None:
            self.close()
        self._wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, len(services), 0, self.node.context.handle)
        self._one = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.node.context.handle)

    def poll(self) -> bool:
        """Take from the next entity; True if it had something (then dispatched)."""
        if not self.entities:
            return False
        e = self.entities[self._next]
        self._next = (self._next + 1) % len(self.entities)
        return self._dispatch(e)

    def _dispatch(self, e) -> bool:
        header = None
        try:
            if isinstance(e, Service):
                with e.handle:
                    request, header = e.handle.service_take_request(e.srv_type.Request)
                if header is None:
                    return False
                e.send_response(e.callback(request, e.srv_type.Response()), header)
                return True
            with e.handle:
                taken = e.handle.take_message(e.msg_type, e.raw)
            if taken is None:
                return False
            e.callback(taken[0])
        except Exception as exc:    # noqa: BLE001 - reported and counted, the loop goes on
            self.errors += 1
            if self.errors in (1, 10, 100, 1000):
                name = getattr(e, "srv_name", None) or getattr(e, "topic_name", "?")
                self.node.get_logger().error(f"callback of {name} failed ({self.errors} so far): "
                                             f"{type(exc).__name__}: {exc}")
            if header is not None:      # the caller gets an answer, not a wait until its own timeout
                self._refuse(e, header, f"{type(exc).__name__}: {' '.join(str(exc).split())}")
        return True

    @staticmethod
    def _refuse(service, header, why: str) -> None:
        """Answer a call whose callback raised: a default response, success false and the reason where the
        type has those fields (std_srvs, lifecycle_msgs/ChangeState)."""
        response = service.srv_type.Response()
        if hasattr(response, "success"):
            response.success = False
        if hasattr(response, "message"):
            response.message = why
        try:
            service.send_response(response, header)
        except Exception:           # noqa: BLE001 - the client is gone: nothing to answer
            pass

    def poll_all(self) -> None:
        """Every entity once."""
        for _ in range(len(self.entities)):
            self.poll()

    def wait(self, timeout: float) -> None:
        """Block up to ``timeout`` [s] until any entity has something, then dispatch every ready one."""
        ws = self._wait_set
        ws.clear_entities()
        for e in self.all:
            if isinstance(e, Service):
                ws.add_service(e.handle)
            else:
                ws.add_subscription(e.handle)
        ws.wait(max(0, int(timeout * 1e9)))
        ready = {*ws.get_ready_entities("subscription"), *ws.get_ready_entities("service")}
        if ready:
            for e in self.all:
                if e.handle.pointer in ready:
                    self._dispatch(e)

    def wait_for(self, subscription, timeout: float) -> None:
        """Block up to ``timeout`` [s] until ``subscription`` has a message (nothing dispatched): a wait on
        one entity, a few microseconds cheaper per wake-up than ``wait``."""
        ws = self._one
        ws.clear_entities()
        ws.add_subscription(subscription.handle)
        ws.wait(max(0, int(timeout * 1e9)))
