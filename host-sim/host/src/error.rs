//! The error of every host workflow: bad input (files, options, data; the command line's exit
//! status 2), an internal failure (a bug; exit status 1) or a check the command was asked to
//! make that failed (exit status 3), with a message that says what and where.

/// Why a command failed; decides the exit status.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// Bad input (files, options, data): exit status 2.
    BadInput(String),
    /// A failure that is not the user's: exit status 1.
    Internal(String),
    /// The work ran and its result fails a check it was asked to make (e.g. a fault of
    /// `dynamocap faults` over its bound): exit status 3.
    CheckFailed(String),
}

impl Error {
    /// Bad input with a message.
    pub fn bad(msg: impl Into<String>) -> Self {
        Error::BadInput(msg.into())
    }
    /// An internal failure with a message.
    pub fn internal(msg: impl Into<String>) -> Self {
        Error::Internal(msg.into())
    }
    /// A failed check with a message.
    pub fn failed(msg: impl Into<String>) -> Self {
        Error::CheckFailed(msg.into())
    }
    /// The message.
    pub fn message(&self) -> &str {
        match self {
            Error::BadInput(m) | Error::Internal(m) | Error::CheckFailed(m) => m,
        }
    }
    /// The documented exit status.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::BadInput(_) => 2,
            Error::Internal(_) => 1,
            Error::CheckFailed(_) => 3,
        }
    }
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.message())
    }
}

impl std::error::Error for Error {}

/// Result of a command.
pub type Result<T = ()> = std::result::Result<T, Error>;
