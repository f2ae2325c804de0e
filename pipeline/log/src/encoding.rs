//! [`Encoding`]: the two ROS wire encodings and their MCAP names.

/// A wire encoding of ROS messages, and the matching MCAP encodings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Encoding {
    /// ROS2: message encoding `cdr`, schema encoding `ros2msg`, profile `ros2`.
    #[default]
    Ros2Cdr,
    /// ROS1: message encoding `ros1`, schema encoding `ros1msg`, profile `ros1`.
    Ros1,
}

impl Encoding {
    /// The MCAP channel `message_encoding`: `cdr` or `ros1`.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Encoding::Ros2Cdr => "cdr",
            Encoding::Ros1 => "ros1",
        }
    }

    /// The MCAP schema `encoding`: `ros2msg` or `ros1msg`.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Ros2Cdr => "ros2msg",
            Encoding::Ros1 => "ros1msg",
        }
    }

    /// The MCAP header profile: `ros2` or `ros1`.
    pub fn profile(self) -> &'static str {
        match self {
            Encoding::Ros2Cdr => "ros2",
            Encoding::Ros1 => "ros1",
        }
    }

    /// The encoding with this MCAP `message_encoding`, if supported.
    pub fn from_message_encoding(message_encoding: &str) -> Option<Encoding> {
        match message_encoding {
            "cdr" => Some(Encoding::Ros2Cdr),
            "ros1" => Some(Encoding::Ros1),
            _ => None,
        }
    }
}
