//! How a workflow tells its caller what happens while it works: warnings and the progress of
//! long tasks go to an [`Observer`] (the library prints nothing; the `dynamocap` binary prints
//! warnings as `warning: ...` and draws a progress line on a terminal).

/// Receives a workflow's warnings and progress, in the order they happen.
///
/// `Send` because tuning reports progress from its worker threads (through a mutex).
pub trait Observer: Send {
    /// Something the user should know that does not stop the work (a trial whose time stamps
    /// do not increase, a model load warning, a run of an evaluation that failed).
    fn warning(&mut self, message: &str);

    /// `done` of `total` steps of the task `label` (`label` may be empty); `done == total`
    /// when it ends. Only tasks long enough to be worth showing report progress.
    fn progress(&mut self, label: &str, done: usize, total: usize);
}

/// An observer that keeps nothing: for callers that want neither warnings nor progress.
#[derive(Debug, Default, Clone, Copy)]
pub struct Quiet;

impl Observer for Quiet {
    fn warning(&mut self, _message: &str) {}
    fn progress(&mut self, _label: &str, _done: usize, _total: usize) {}
}
