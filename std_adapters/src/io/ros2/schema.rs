//! The `ros2msg` schema texts of the messages, as rosbag2 and the official MCAP ROS 2 writers
//! store them: the message definition, then each dependency after a line of 80 `=` and a
//! `MSG: pkg/Type` line (comments stripped).

/// MCAP schema encoding of ROS 2 message definitions.
pub const SCHEMA_ENCODING: &str = "ros2msg";

/// ROS 2 type name of a point cloud (the MCAP schema name).
pub const POINTCLOUD2_TYPE: &str = "sensor_msgs/msg/PointCloud2";

/// ROS 2 type name of a stamped pose (the MCAP schema name).
pub const POSE_STAMPED_TYPE: &str = "geometry_msgs/msg/PoseStamped";

/// The definition of `sensor_msgs/msg/PointCloud2` with its dependencies, byte for byte as
/// the official Python MCAP ROS 2 writer stores it.
pub const POINTCLOUD2_SCHEMA: &str = "\
std_msgs/Header header
uint32 height
uint32 width
PointField[] fields
bool    is_bigendian
uint32  point_step
uint32  row_step
uint8[] data
bool is_dense
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: sensor_msgs/PointField
uint8 INT8    = 1
uint8 UINT8   = 2
uint8 INT16   = 3
uint8 UINT16  = 4
uint8 INT32   = 5
uint8 UINT32  = 6
uint8 FLOAT32 = 7
uint8 FLOAT64 = 8
string name
uint32 offset
uint8  datatype
uint32 count
";

/// The definition of `geometry_msgs/msg/PoseStamped` with its dependencies.
pub const POSE_STAMPED_SCHEMA: &str = "\
std_msgs/Header header
Pose pose
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Pose
Point position
Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";

/// The type name of `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE_TYPE: &str = "tf2_msgs/msg/TFMessage";

/// The definition of `tf2_msgs/msg/TFMessage` with its dependencies, in the layout of the
/// other schema texts here.
pub const TF_MESSAGE_SCHEMA: &str = "\
geometry_msgs/TransformStamped[] transforms
================================================================================
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
Transform transform
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Transform
Vector3 translation
Quaternion rotation
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
";
