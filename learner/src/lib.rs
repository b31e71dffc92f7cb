//! The learner: PI² (Theodorou, Buchli, Schaal 2010) over the paper's three tasks, model-free,
//! talking to one or more `rt-daemon`s over iceoryx2. It never links the simulator: what it
//! knows of a rollout is the trace the daemon sends back.
//!
//! So far: the PI² update ([`pi2`]) over the basis matrix of the controller's own bases
//! ([`features`]), a vertical-jump learning session ([`learn`]) and its run directory
//! ([`run_dir`], figures by [`plot`]), the client to a daemon ([`client`]), starting a simulated
//! daemon when none answers ([`spawn`]), policy files ([`policy_file`]), and the metrics and
//! costs of a trace ([`metrics`]). The long jump, hopping, several sessions and the
//! hardware-twin step follow (issue 4).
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
