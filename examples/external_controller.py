#!/usr/bin/env python3
"""A controller of your own for the amb_plant plant node, using nothing but rclpy and standard messages.

Contract (docs/ros.md, "Interface contract"): read sensor_msgs/JointState on amb/sensor (position = x, y [m],
spin angle [rad]); answer each sample at once with geometry_msgs/Vector3Stamped on amb/command
(vector.x, vector.y = control voltages [V]) carrying the sample's header.stamp. A repeated stamp is
answered with the same command. This one is a PD law at the plant's 10 kHz sample rate.

QoS (docs/ros.md, "QoS"): against a lockstep plant both topics reliable with a deep queue, so that no sample
is lost; against a realtime plant (-p realtime:=true) best effort, keep last 1, so that the controller
always answers the newest sample instead of working through a queue of stale ones.

    python3 examples/external_controller.py [--ros-args -p kp:=24796.5 -p kd:=18.251 -p realtime:=false]
"""

import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState

LOCKSTEP = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)
REALTIME = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT)


class PDController(Node):
    def __init__(self):
        super().__init__("external_controller")
        self.kp = self.declare_parameter("kp", 24796.5).value       # [V/m]
        self.kd = self.declare_parameter("kd", 18.251).value        # [V s/m]
        self.dt = 1.0 / self.declare_parameter("rate_hz", 10000.0).value
        self.v_max = self.declare_parameter("v_max", 10.0).value    # [V]
        qos = REALTIME if self.declare_parameter("realtime", False).value else LOCKSTEP
        self.pub = self.create_publisher(Vector3Stamped, "amb/command", qos)
        self.create_subscription(JointState, "amb/sensor", self.on_sample, qos)
        self.last = None          # (stamp, x, y) of the previous sample
        self.cmd = Vector3Stamped()

    def on_sample(self, msg: JointState) -> None:
        x, y = msg.position[0], msg.position[1]
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if self.last is None or stamp != self.last[0]:
            px, py = (x, y) if self.last is None else self.last[1:]
            self.cmd.vector.x = self.clamp(self.kp * x + self.kd * (x - px) / self.dt)
            self.cmd.vector.y = self.clamp(self.kp * y + self.kd * (y - py) / self.dt)
            self.last = (stamp, x, y)
        self.cmd.header.stamp = msg.header.stamp
        self.pub.publish(self.cmd)

    def clamp(self, v: float) -> float:
        return max(-self.v_max, min(self.v_max, v))


def main():
    rclpy.init()
    node = PDController()
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):   # Ctrl-C, or SIGTERM via rclpy's handler
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
