"""ROS 2 message definitions and the conversion of paw messages into them.

``record`` writes these with ``mcap_ros2`` (CDR, schemas embedded as ``ros2msg`` text, so
rosbag2 and Foxglove read the file without a ROS install). ``serve`` sends the same structures
as JSON. The definitions follow the ROS 2 interfaces: geometry_msgs/WrenchStamped,
vision_msgs/Classification (vision_msgs 4.x: header + ObjectHypothesis[] with class_id and
score) and diagnostic_msgs/DiagnosticArray.
"""
SEP = "=" * 80 + "\n"

_HEADER = """MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
""" + SEP + """MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""

WRENCH_STAMPED = ("geometry_msgs/msg/WrenchStamped", """std_msgs/Header header
geometry_msgs/Wrench wrench
""" + SEP + _HEADER + SEP + """MSG: geometry_msgs/Wrench
Vector3  force
Vector3  torque
""" + SEP + """MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
""")

CLASSIFICATION = ("vision_msgs/msg/Classification", """std_msgs/Header header
ObjectHypothesis[] results
""" + SEP + _HEADER + SEP + """MSG: vision_msgs/ObjectHypothesis
string class_id
float64 score
""")

DIAGNOSTIC_ARRAY = ("diagnostic_msgs/msg/DiagnosticArray", """std_msgs/Header header
DiagnosticStatus[] status
""" + SEP + _HEADER + SEP + """MSG: diagnostic_msgs/DiagnosticStatus
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3
byte level
string name
string message
string hardware_id
KeyValue[] values
""" + SEP + """MSG: diagnostic_msgs/KeyValue
string key
string value
""")

TOPICS = {"force": "/paw/force", "terrain": "/paw/terrain", "status": "/diagnostics"}
SCHEMAS = {"force": WRENCH_STAMPED, "terrain": CLASSIFICATION, "status": DIAGNOSTIC_ARRAY}


def stamp(seconds):
    """builtin_interfaces/Time from float seconds."""
    ns = int(round(seconds * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def msg_time(msg, clock=None, device_us=None):
    """Host seconds of a device time: through the clock when mapped, else device seconds."""
    device_us = msg.t_device_us if device_us is None else device_us
    if msg.t_host is not None and clock is not None and clock.ready:
        return clock.to_host(device_us)
    return device_us * 1e-6


def to_ros(msg, frame_id="paw", clock=None, hardware_id="trace_paw"):
    """The ROS 2 structure (dict) for a force, terrain or status message; None for others."""
    if msg.kind == "force":
        header = {"stamp": stamp(msg_time(msg, clock)), "frame_id": frame_id}
        return {"header": header, "wrench": {
            "force": {"x": msg.fx, "y": msg.fy, "z": msg.fz},
            "torque": {"x": 0.0, "y": 0.0, "z": 0.0}}}
    if msg.kind == "terrain":
        header = {"stamp": stamp(msg_time(msg, clock, msg.impact_t_us)), "frame_id": frame_id}
        ranked = sorted(msg.probabilities.items(), key=lambda kv: -kv[1])
        return {"header": header, "results": [{"class_id": name, "score": float(p)}
                                              for name, p in ranked]}
    if msg.kind == "status":
        header = {"stamp": stamp(msg_time(msg, clock)), "frame_id": frame_id}
        level = 0 if not msg.faults else (2 if msg.fault_names and set(msg.fault_names) &
                                          {"camera", "force_model"} else 1)
        values = [{"key": k, "value": str(msg.fields[k])} for k in msg.fields
                  if k not in ("fault_text", "fault_names")]
        values.append({"key": "fault_names", "value": ",".join(msg.fault_names)})
        return {"header": header, "status": [{
            "level": level, "name": "trace_paw", "message": msg.fault_text or "OK",
            "hardware_id": hardware_id, "values": values}]}
    return None
