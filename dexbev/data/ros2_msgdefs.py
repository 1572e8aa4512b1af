"""ROS 2 message definitions (``ros2msg`` text, dependencies after ``===`` separators) for the MCAP
messages dexbev writes: ``sensor_msgs/JointState``, ``Image``, ``CameraInfo`` and ``tf2_msgs/TFMessage``.

Readers do not need these (each MCAP file carries its schemas); ``write_episode_mcap`` does.
"""

_SEP = "=" * 80 + "\n"

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"


def _with_deps(main: str, *deps: tuple[str, str]) -> str:
    return main + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps)


JOINT_STATE = _with_deps(
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n",
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
)

IMAGE = _with_deps(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\n"
    "uint8[] data\n",
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
)

CAMERA_INFO = _with_deps(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\n"
    "float64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
    (
        "sensor_msgs/RegionOfInterest",
        "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    ),
)

TF_MESSAGE = _with_deps(
    "geometry_msgs/TransformStamped[] transforms\n",
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    ),
    ("std_msgs/Header", _HEADER),
    ("builtin_interfaces/Time", _TIME),
    ("geometry_msgs/Transform", "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"),
)

MSGDEFS = {
    "sensor_msgs/msg/JointState": JOINT_STATE,
    "sensor_msgs/msg/Image": IMAGE,
    "sensor_msgs/msg/CameraInfo": CAMERA_INFO,
    "tf2_msgs/msg/TFMessage": TF_MESSAGE,
}
