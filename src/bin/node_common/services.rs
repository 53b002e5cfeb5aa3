//! The node's parameter services (`rcl_interfaces`: `~/list_parameters`, `~/get_parameters`,
//! `~/get_parameter_types`, `~/describe_parameters`, `~/set_parameters`,
//! `~/set_parameters_atomically`) and `/parameter_events`, served from the library's
//! [`ParamTable`]. They replace ros2-client's `Spinner`, which would also open a second `/clock`
//! reader typed `builtin_interfaces/Time` (an "Inconsistent topic" error beside the node's own
//! `rosgraph_msgs/Clock` reader) and whose parameter store has no read-only parameters or
//! descriptions.
//!
//! Reads are answered by the service task from the shared table; a set is handed to the node's
//! main loop ([`SetRequest`]), which checks and applies it to its core and answers.

use std::sync::{Arc, Mutex};

use anyhow::Result;
use futures::{StreamExt, pin_mut};
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use ros2_client::{Name, Node, Publisher, ServiceMapping, ServiceTypeName};

use risk_guidance::ros::node_params::{ParamDecl, ParamTable, ParamValue};

use super::NodeSetup;

/// A set request for the main loop: the changes, whether all or nothing, and where to answer
/// (one result per change; atomic: one result for all).
pub struct SetRequest {
    /// `(name, value)` pairs in request order.
    pub changes: Vec<(String, ParamValue)>,
    /// `set_parameters_atomically`.
    pub atomic: bool,
    /// The answer.
    pub reply: tokio::sync::oneshot::Sender<Vec<Result<(), String>>>,
}

fn to_raw(v: &ParamValue) -> raw::ParameterValue {
    let mut r = raw::ParameterValue {
        ptype: v.type_code(),
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: Vec::new(),
        bool_array: Vec::new(),
        int_array: Vec::new(),
        double_array: Vec::new(),
        string_array: Vec::new(),
    };
    match v {
        ParamValue::NotSet => {}
        ParamValue::Bool(b) => r.boolean_value = *b,
        ParamValue::Integer(i) => r.int_value = *i,
        ParamValue::Double(x) => r.double_value = *x,
        ParamValue::String(s) => r.string_value = s.clone(),
        ParamValue::BoolArray(a) => r.bool_array = a.clone(),
        ParamValue::IntegerArray(a) => r.int_array = a.clone(),
        ParamValue::DoubleArray(a) => r.double_array = a.clone(),
        ParamValue::StringArray(a) => r.string_array = a.clone(),
    }
    r
}

fn from_raw(r: &raw::ParameterValue) -> Result<ParamValue, String> {
    Ok(match r.ptype {
        0 => ParamValue::NotSet,
        1 => ParamValue::Bool(r.boolean_value),
        2 => ParamValue::Integer(r.int_value),
        3 => ParamValue::Double(r.double_value),
        4 => ParamValue::String(r.string_value.clone()),
        6 => ParamValue::BoolArray(r.bool_array.clone()),
        7 => ParamValue::IntegerArray(r.int_array.clone()),
        8 => ParamValue::DoubleArray(r.double_array.clone()),
        9 => ParamValue::StringArray(r.string_array.clone()),
        t => return Err(format!("parameter type {t} is not supported")),
    })
}

fn describe(d: Option<&ParamDecl>, name: &str) -> raw::ParameterDescriptor {
    let mut out = raw::ParameterDescriptor {
        name: name.to_string(),
        r#type: 0,
        description: String::new(),
        additional_constraints: String::new(),
        read_only: false,
        dynamic_typing: false,
        floating_point_range: Vec::new(),
        integer_range: Vec::new(),
    };
    if let Some(d) = d {
        out.r#type = d.value.type_code();
        out.description = d.description.clone();
        out.additional_constraints = d.constraints.clone();
        out.read_only = d.read_only;
        if let (Some((lo, hi)), ParamValue::Double(_)) = (d.range, &d.value) {
            out.floating_point_range = vec![raw::FloatingPointRange {
                from_value: lo,
                to_value: hi,
                step: 0.0,
            }];
        }
    }
    out
}

fn result(r: &Result<(), String>) -> raw::SetParametersResult {
    raw::SetParametersResult {
        successful: r.is_ok(),
        reason: r.as_ref().err().cloned().unwrap_or_default(),
    }
}

/// The running parameter services.
pub struct Services {
    /// Set requests for the main loop ([`answer_set`]).
    pub sets: tokio::sync::mpsc::Receiver<SetRequest>,
    task: tokio::task::JoinHandle<()>,
}

impl Services {
    /// Stops the service task and drops its servers, before the node and the DDS context go
    /// (dropped later, a reader's removal fails against a stopped participant).
    pub async fn stop(self) {
        self.task.abort();
        let _ = self.task.await;
    }
}

/// Creates the six servers and the event publisher and serves them on the runtime.
pub fn spawn_parameter_services(
    node: &mut Node,
    ctx: &ros2_client::Context,
    setup: &NodeSetup,
    table: Arc<Mutex<ParamTable>>,
) -> Result<Services> {
    let fqn = if setup.namespace == "/" {
        format!("/{}", setup.name)
    } else {
        format!("{}/{}", setup.namespace, setup.name)
    };
    // rclpy's parameter clients use the services' default QoS (reliable, volatile).
    let qos = super::reliable(10);
    macro_rules! server {
        ($srv:literal, $ty:literal) => {{
            let name = Name::new(&fqn, $srv)
                .map_err(|e| anyhow::anyhow!("service name {fqn}/{}: {e:?}", $srv))?;
            node.create_server(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", $ty),
                qos.clone(),
                qos.clone(),
            )
            .map_err(|e| anyhow::anyhow!("service {fqn}/{}: {e:?}", $srv))?
        }};
    }
    let list: ros2_client::Server<ListParametersRequest, ListParametersResponse> =
        server!("list_parameters", "ListParameters");
    let get: ros2_client::Server<GetParametersRequest, GetParametersResponse> =
        server!("get_parameters", "GetParameters");
    let types: ros2_client::Server<GetParameterTypesRequest, GetParameterTypesResponse> =
        server!("get_parameter_types", "GetParameterTypes");
    let desc: ros2_client::Server<DescribeParametersRequest, DescribeParametersResponse> =
        server!("describe_parameters", "DescribeParameters");
    let set: ros2_client::Server<SetParametersRequest, SetParametersResponse> =
        server!("set_parameters", "SetParameters");
    let set_atomic: ros2_client::Server<SetParametersRequest, SetParametersAtomicallyResponse> =
        server!("set_parameters_atomically", "SetParametersAtomically");
    let events: Publisher<raw::ParameterEvent> = node
        .create_publisher(&ctx.get_parameter_events_topic(), None)
        .map_err(|e| anyhow::anyhow!("/parameter_events: {e:?}"))?;
    let (tx, rx) = tokio::sync::mpsc::channel::<SetRequest>(8);
    let task = tokio::spawn(async move {
        let list_s = list.receive_request_stream();
        let get_s = get.receive_request_stream();
        let types_s = types.receive_request_stream();
        let desc_s = desc.receive_request_stream();
        let set_s = set.receive_request_stream();
        let atomic_s = set_atomic.receive_request_stream();
        pin_mut!(list_s, get_s, types_s, desc_s, set_s, atomic_s);
        // A set's changes are applied by the main loop; the answer and the event follow.
        let apply = |changes: Vec<(String, ParamValue)>, atomic: bool| {
            let tx = tx.clone();
            async move {
                let (reply, answer) = tokio::sync::oneshot::channel();
                let n = changes.len();
                if tx
                    .send(SetRequest {
                        changes,
                        atomic,
                        reply,
                    })
                    .await
                    .is_err()
                {
                    return vec![Err("the node is shutting down".to_string()); n.max(1)];
                }
                answer.await.unwrap_or_else(|_| {
                    vec![Err("the node is shutting down".to_string()); n.max(1)]
                })
            }
        };
        let decode = |ps: &[raw::Parameter]| -> Vec<Result<(String, ParamValue), String>> {
            ps.iter()
                .map(|p| from_raw(&p.value).map(|v| (p.name.clone(), v)))
                .collect()
        };
        let event = |changed: Vec<String>| {
            let t = table.lock().unwrap();
            let changed_parameters: Vec<raw::Parameter> = changed
                .iter()
                .filter_map(|n| {
                    t.get(n).map(|d| raw::Parameter {
                        name: n.clone(),
                        value: to_raw(&d.value),
                    })
                })
                .collect();
            raw::ParameterEvent {
                stamp: ros2_client::builtin_interfaces::Time::now(),
                node: fqn.clone(),
                new_parameters: Vec::new(),
                changed_parameters,
                deleted_parameters: Vec::new(),
            }
        };
        loop {
            futures::select! {
                r = list_s.select_next_some() => if let Ok((id, req)) = r {
                    let (names, prefixes) = table.lock().unwrap().list(&req.prefixes, req.depth);
                    let resp = ListParametersResponse { result: ListParametersResult { names, prefixes } };
                    if let Err(e) = list.async_send_response(id, resp).await { log::warn!("list_parameters reply: {e:?}"); }
                },
                r = get_s.select_next_some() => if let Ok((id, req)) = r {
                    let values = { let t = table.lock().unwrap();
                        req.names.iter().map(|n| t.get(n).map(|d| to_raw(&d.value)).unwrap_or_else(|| to_raw(&ParamValue::NotSet))).collect() };
                    if let Err(e) = get.async_send_response(id, GetParametersResponse { values }).await { log::warn!("get_parameters reply: {e:?}"); }
                },
                r = types_s.select_next_some() => if let Ok((id, req)) = r {
                    let values = { let t = table.lock().unwrap();
                        req.names.iter().map(|n| t.get(n).map(|d| d.value.type_code()).unwrap_or(0)).collect() };
                    if let Err(e) = types.async_send_response(id, GetParameterTypesResponse { values }).await { log::warn!("get_parameter_types reply: {e:?}"); }
                },
                r = desc_s.select_next_some() => if let Ok((id, req)) = r {
                    let values = { let t = table.lock().unwrap(); req.names.iter().map(|n| describe(t.get(n), n)).collect() };
                    if let Err(e) = desc.async_send_response(id, DescribeParametersResponse { values }).await { log::warn!("describe_parameters reply: {e:?}"); }
                },
                r = set_s.select_next_some() => if let Ok((id, req)) = r {
                    // Undecodable entries fail on their own; the rest go to the node in order.
                    let decoded = decode(&req.parameter);
                    let good: Vec<(String, ParamValue)> = decoded.iter().filter_map(|d| d.as_ref().ok().cloned()).collect();
                    let mut answers = if good.is_empty() { Vec::new() } else { apply(good.clone(), false).await }.into_iter();
                    let results: Vec<Result<(), String>> = decoded.iter().map(|d| match d {
                        Err(e) => Err(e.clone()),
                        Ok(_) => answers.next().unwrap_or_else(|| Err("no answer".into())),
                    }).collect();
                    let changed: Vec<String> = decoded.iter().zip(&results)
                        .filter_map(|(d, r)| match (d, r) { (Ok((n, _)), Ok(())) => Some(n.clone()), _ => None }).collect();
                    let results = results.iter().map(result).collect();
                    if let Err(e) = set.async_send_response(id, SetParametersResponse { results }).await { log::warn!("set_parameters reply: {e:?}"); }
                    if !changed.is_empty() && let Err(e) = events.async_publish(event(changed)).await { log::warn!("/parameter_events: {e:?}"); }
                },
                r = atomic_s.select_next_some() => if let Ok((id, req)) = r {
                    let decoded: Result<Vec<(String, ParamValue)>, String> = decode(&req.parameter).into_iter().collect();
                    let r = match decoded {
                        Err(e) => Err(e),
                        Ok(ch) => apply(ch.clone(), true).await.into_iter().next().unwrap_or(Ok(())).map(|()| ch),
                    };
                    let res = result(&r.as_ref().map(|_| ()).map_err(|e| e.clone()));
                    if let Err(e) = set_atomic.async_send_response(id, SetParametersAtomicallyResponse { result: res }).await { log::warn!("set_parameters_atomically reply: {e:?}"); }
                    if let Ok(ch) = r && !ch.is_empty() && let Err(e) = events.async_publish(event(ch.into_iter().map(|(n, _)| n).collect())).await { log::warn!("/parameter_events: {e:?}"); }
                },
                complete => break,
            }
        }
    });
    Ok(Services { sets: rx, task })
}

/// Answers a set request from the main loop: checks every change with the table's rules and
/// applies it with `apply` (the node's core), all or nothing when atomic.
pub fn answer_set(
    table: &Mutex<ParamTable>,
    req: SetRequest,
    apply: impl FnMut(&ParamTable, &[(String, ParamValue)]) -> Result<(), String>,
) {
    use risk_guidance::ros::node_params::{set_atomically, set_each};
    let mut t = table.lock().unwrap();
    let results = if req.atomic {
        vec![set_atomically(&mut t, &req.changes, apply)]
    } else {
        set_each(&mut t, &req.changes, apply)
    };
    for (i, (n, v)) in req.changes.iter().enumerate() {
        match &results[if req.atomic { 0 } else { i }] {
            Ok(()) => log::info!("parameter {n} set to {}", v.to_yaml()),
            Err(e) => log::warn!("parameter {n} not set: {e}"),
        }
    }
    let _ = req.reply.send(results);
}
