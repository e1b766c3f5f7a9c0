//! The crate's error type: every error names the TraCI command (or the step of starting
//! SUMO) it happened in.

use std::time::Duration;
use thiserror::Error;

/// Everything that can go wrong talking to SUMO or running it.
#[derive(Debug, Error)]
pub enum TraciError {
    /// No reply within the socket timeout: SUMO hangs or is far too slow.
    #[error("TraCI `{command}`: no reply from SUMO within {timeout:?} (it hangs, or is stopped)")]
    Timeout {
        /// The command.
        command: String,
        /// The read/write timeout that ran out.
        timeout: Duration,
    },
    /// SUMO closed the connection (it exited or crashed).
    #[error("TraCI `{command}`: SUMO closed the connection{detail}")]
    Closed {
        /// The command.
        command: String,
        /// What is known of SUMO's end (exit status, last output), with a leading `: `.
        detail: String,
    },
    /// Another socket error.
    #[error("TraCI `{command}`: {source}")]
    Io {
        /// The command.
        command: String,
        /// The cause.
        source: std::io::Error,
    },
    /// SUMO's reply is not what the protocol says it is.
    #[error("TraCI `{command}`: protocol error: {detail}")]
    Protocol {
        /// The command.
        command: String,
        /// What was wrong.
        detail: String,
    },
    /// SUMO answered the command with an error status (unknown vehicle, bad lane, ...).
    #[error("TraCI `{command}`: SUMO refused it ({status}): {message}")]
    Refused {
        /// The command.
        command: String,
        /// `error` or `not implemented`.
        status: &'static str,
        /// SUMO's message.
        message: String,
    },
    /// SUMO's TraCI API is older than the one pherl's encoding follows.
    #[error(
        "SUMO {sumo} speaks TraCI API version {api}; pherl needs version {need} or newer \
         (SUMO 1.28 has 22): install it with `pip install eclipse-sumo==1.28.0`"
    )]
    VersionTooOld {
        /// SUMO's version string.
        sumo: String,
        /// Its API version.
        api: i32,
        /// The oldest pherl accepts.
        need: i32,
    },
    /// `sumo` is not installed (or not where it was said to be).
    #[error("{0}")]
    SumoMissing(String),
    /// The remote port was taken by another program.
    #[error("port {port} on 127.0.0.1 is taken: SUMO could not listen on it ({output})")]
    PortTaken {
        /// The port.
        port: u16,
        /// SUMO's message.
        output: String,
    },
    /// SUMO could not be started, or exited before pherl could connect.
    #[error("starting sumo ({command}): {detail}")]
    Start {
        /// The command line.
        command: String,
        /// What happened (exit status and SUMO's output, or the deadline).
        detail: String,
    },
}

/// The crate's result type.
pub type Result<T, E = TraciError> = std::result::Result<T, E>;
