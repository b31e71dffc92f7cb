#![doc = include_str!("../README.md")]
#![no_std]
#![warn(missing_docs)]

pub mod basis;
pub mod contact;
pub mod eta;
pub mod hop;
pub mod jump;
pub mod kinematics;
pub mod motion;
pub mod policy;
pub mod safety;
pub mod sea;
pub mod types;

pub use types::{Command, Joints, Sensors};
