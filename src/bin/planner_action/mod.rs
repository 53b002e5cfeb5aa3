//! The planner's `compute_reference_path` action server (`risk_guidance_msgs/action/
//! ComputeReferencePath`, ros2-client's `AsyncActionServer`). Goals are accepted, then handed
//! to the node's main loop ([`ActionGoal`]), which plans and answers with an [`Outcome`];
//! feedback (expansions, elapsed time) is published every 0.5 s meanwhile. A cancel request
//! for an executing goal is accepted and raises its flag; the main loop stops the plan and
//! answers `CANCELED`. Results: SUCCEEDED with error code 0, CANCELED, or ABORTED with the
//! plan's error code and message (Nav2's convention).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Result;
use ros2_client::action::{ActionServerQosPolicies, AsyncActionServer, GoalEndStatus};
use ros2_client::{ActionTypeName, Message, Name, Node, ServiceMapping};
use serde::{Deserialize, Serialize};

use risk_guidance::ros::{
    ComputeReferencePathFeedback, ComputeReferencePathGoal, ComputeReferencePathResult,
    Duration as RosDuration, PlanStatus,
};

/// The goal on the wire.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Goal(pub ComputeReferencePathGoal);
impl Message for Goal {}

/// The result on the wire.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Res(pub ComputeReferencePathResult);
impl Message for Res {}

/// The feedback on the wire.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Feedback(pub ComputeReferencePathFeedback);
impl Message for Feedback {}

/// A goal for the main loop.
pub struct ActionGoal {
    /// The goal.
    pub goal: ComputeReferencePathGoal,
    /// Raised when the client cancels.
    pub cancel: Arc<AtomicBool>,
    /// Calls of the planner's cancel check (one per 4096 expansions).
    pub progress: Arc<AtomicU64>,
    /// The answer.
    pub reply: tokio::sync::oneshot::Sender<ComputeReferencePathResult>,
}

/// A result with a code and a message only.
pub fn failure(code: u16, msg: String, planning_time_s: f64) -> ComputeReferencePathResult {
    ComputeReferencePathResult {
        error_code: code,
        error_msg: msg,
        planning_time: duration(planning_time_s),
        ..ComputeReferencePathResult::default()
    }
}

/// `builtin_interfaces/Duration` of seconds.
pub fn duration(s: f64) -> RosDuration {
    let s = s.max(0.0);
    RosDuration {
        sec: s.floor().min(i32::MAX as f64) as i32,
        nanosec: ((s - s.floor()) * 1e9).min(999_999_999.0) as u32,
    }
}

/// The cancel flag of each executing goal.
type CancelFlags = Arc<Mutex<Vec<(ros2_client::action_msgs::GoalId, Arc<AtomicBool>)>>>;

/// The running action server.
pub struct ActionService {
    /// Goals for the main loop.
    pub goals: tokio::sync::mpsc::Receiver<ActionGoal>,
    task: tokio::task::JoinHandle<()>,
}

impl ActionService {
    /// Stops the server (and every goal's task) before the node goes.
    pub async fn stop(self) {
        self.task.abort();
        let _ = self.task.await;
    }
}

/// Creates the action server `name` (resolved like a topic) and serves it on the runtime.
pub fn spawn(node: &mut Node, name: Name) -> Result<ActionService> {
    let qos = ActionServerQosPolicies {
        goal_service: node_qos(),
        result_service: node_qos(),
        cancel_service: node_qos(),
        feedback_publisher: node_qos(),
        status_publisher: latched_status(),
    };
    let server = node
        .create_action_server::<Goal, Res, Feedback>(
            ServiceMapping::Enhanced,
            &name,
            &ActionTypeName::new("risk_guidance_msgs", "ComputeReferencePath"),
            qos,
        )
        .map_err(|e| anyhow::anyhow!("action {name:?}: {e:?}"))?;
    let server = Arc::new(AsyncActionServer::new(server));
    let (tx, rx) = tokio::sync::mpsc::channel::<ActionGoal>(8);
    let task = tokio::spawn(async move {
        let flags: CancelFlags = Arc::default();
        let mut goals = tokio::task::JoinSet::new();
        loop {
            tokio::select! {
                h = server.receive_new_goal() => {
                    let Ok(h) = h else { continue };
                    let id = h.goal_id();
                    let Some(Goal(goal)) = server.get_new_goal(h.clone()) else { continue };
                    let Ok(accepted) = server.accept_goal(h).await else { continue };
                    let Ok(exec) = server.start_executing_goal(accepted).await else { continue };
                    let cancel = Arc::new(AtomicBool::new(false));
                    let progress = Arc::new(AtomicU64::new(0));
                    flags.lock().unwrap().push((id, cancel.clone()));
                    let (reply, answer) = tokio::sync::oneshot::channel();
                    log::info!("compute_reference_path: goal accepted ({:.1}, {:.1}){}",
                        goal.goal.pose.position.x, goal.goal.pose.position.y,
                        if goal.use_start { " from a given start" } else { "" });
                    if tx.send(ActionGoal { goal, cancel: cancel.clone(), progress: progress.clone(), reply }).await.is_err() {
                        break;
                    }
                    let (server, flags) = (server.clone(), flags.clone());
                    goals.spawn(async move {
                        let t0 = Instant::now();
                        let mut answer = answer;
                        let mut tick = tokio::time::interval(Duration::from_millis(500));
                        let result = loop {
                            tokio::select! {
                                r = &mut answer => break r.unwrap_or_else(|_| failure(PlanStatus::CANCELED, "the planner is shutting down".into(), t0.elapsed().as_secs_f64())),
                                _ = tick.tick() => {
                                    let calls = progress.load(Ordering::Relaxed);
                                    let fb = ComputeReferencePathFeedback {
                                        expansions: calls.saturating_sub(1) * 4096,
                                        elapsed_time: duration(t0.elapsed().as_secs_f64()),
                                    };
                                    let _ = server.publish_feedback(exec.clone(), Feedback(fb)).await;
                                }
                            }
                        };
                        let status = match result.error_code {
                            PlanStatus::NONE => GoalEndStatus::Succeeded,
                            PlanStatus::CANCELED if cancel.load(Ordering::Relaxed) => GoalEndStatus::Canceled,
                            _ => GoalEndStatus::Aborted,
                        };
                        log::info!("compute_reference_path: {status:?} (error code {}: {})", result.error_code, result.error_msg);
                        flags.lock().unwrap().retain(|(g, _)| *g != id);
                        if let Err(e) = server.send_result_response(exec, status, Res(result)).await {
                            log::warn!("compute_reference_path: result not delivered: {e:?}");
                        }
                    });
                }
                c = server.receive_cancel_request() => {
                    let Ok(c) = c else { continue };
                    let mine: Vec<_> = {
                        let f = flags.lock().unwrap();
                        c.goals().filter(|g| f.iter().any(|(id, _)| id == g)).collect()
                    };
                    for g in &mine {
                        if let Some((_, flag)) = flags.lock().unwrap().iter().find(|(id, _)| id == g) {
                            flag.store(true, Ordering::Relaxed);
                        }
                    }
                    log::info!("compute_reference_path: cancel of {} goal(s) accepted", mine.len());
                    if let Err(e) = server.respond_to_cancel_requests(&c, mine.into_iter()).await {
                        log::warn!("compute_reference_path: cancel response: {e:?}");
                    }
                }
                Some(_) = goals.join_next(), if !goals.is_empty() => {}
            }
        }
    });
    Ok(ActionService { goals: rx, task })
}

fn node_qos() -> ros2_client::QosProfile {
    crate::node_common::reliable(10)
}

fn latched_status() -> ros2_client::QosProfile {
    crate::node_common::latched()
}
