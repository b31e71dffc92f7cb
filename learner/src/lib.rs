//! The learner: PI² (Theodorou, Buchli, Schaal 2010) over the paper's three tasks, model-free,
//! talking to one or more `rt-daemon`s over iceoryx2. It never links the simulator: what it
//! knows of a rollout is the trace the daemon sends back.
//!
//! So far: the client to a daemon ([`client`]), starting a simulated daemon when none answers
//! ([`spawn`]), policy files ([`policy_file`]), the metrics and costs of a trace ([`metrics`]),
//! and the basis matrix PI² will use ([`features`]). PI² and the learning tasks arrive with
//! issue 4.
#![warn(missing_docs)]

pub mod client;
pub mod features;
pub mod learn;
pub mod metrics;
pub mod pi2;
pub mod plot;
pub mod policy_file;
pub mod run_dir;
pub mod spawn;
