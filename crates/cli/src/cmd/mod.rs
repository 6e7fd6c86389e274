//! One module per command.

pub mod compare;
pub mod config;
pub mod fmu;
pub mod golden;
pub mod hexapod;
pub mod realtime;
pub mod run;
pub mod scale;
pub mod soak;
pub mod table;
pub mod track;
pub mod view;
pub mod washout;
