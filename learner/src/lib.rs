//! The learner: PI² (Theodorou, Buchli, Schaal 2010) over the paper's three tasks, model-free,
//! talking to one or more `rt-daemon`s. Its optimiser, tasks and CLI arrive with issue 4; what is
//! here now is the part the controller and the learner must share exactly: the basis matrix PI²
//! works with, computed by the controller's own basis code.
#![warn(missing_docs)]

pub mod features;
