//! The gateway's loop: per exported topic a bus subscriber and a Zenoh publisher behind its
//! rate limiter; the liveliness token; the `@info` and command queryables, answered from this
//! thread (the bus's ports stay on the thread that made them).

use std::any::Any;

use bus::{
    CellStatus, CompliantReference, Goal, NodeInfo, OperatorCommand, Process, RobotState, SimPush,
    Topic, WrenchState,
};
use zenoh::Wait as _;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};

use crate::GatewayPlan;
use crate::commands::{CommandChecks, Decision};
use crate::policy::{RateLimiter, TopicVisitor, visit_all};
use crate::ros::{RosCounters, RosPublisher, SkipKind};

/// Why the gateway could not start or go on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GatewayError {
    /// The interface may not be used (see [`GatewayPlan::check_interface`]).
    Interface(String),
    /// Zenoh refused the configuration, or a session, publisher, queryable or token.
    Zenoh(String),
    /// A port of the bus could not be made.
    Bus(String),
    /// The ROS 2 view (`[gateway.ros] enabled`) could not be built or declared: the cause.
    Ros(String),
}

impl core::fmt::Display for GatewayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GatewayError::Interface(m) => f.write_str(m),
            GatewayError::Zenoh(m) => write!(f, "gateway: zenoh: {m}"),
            GatewayError::Bus(m) => write!(f, "gateway: {m}"),
            GatewayError::Ros(m) => write!(f, "gateway: [gateway.ros] enabled: {m}"),
        }
    }
}

impl std::error::Error for GatewayError {}

fn zenoh_error(what: &str) -> impl Fn(zenoh::Error) -> GatewayError + '_ {
    move |e| GatewayError::Zenoh(format!("{what}: {e}"))
}

/// The bus topics the ROS 2 view is fed from.
const ROS_SOURCES: [&str; 4] = [
    RobotState::NAME,
    CompliantReference::NAME,
    WrenchState::NAME,
    CellStatus::NAME,
];

/// One exported topic: what is read of it on the bus and what goes out on Zenoh.
struct TopicExport<T: Topic> {
    subscriber: bus::Subscriber<T>,
    publisher: Publisher<'static>,
    limiter: RateLimiter,
    key: String,
    /// Whether the ROS 2 view takes this topic's admitted messages.
    keep_admitted: bool,
    /// The messages its limiter admitted in the last poll (when `keep_admitted`): what the
    /// ROS 2 view is fed, so that it never goes faster than the native view.
    admitted: Vec<T>,
    /// The newest message read, and the newest valid one.
    newest: Option<T>,
    newest_valid: Option<T>,
    read: u64,
    sent: u64,
    failed: u64,
}

/// The untyped face of a [`TopicExport`].
trait Export {
    /// Reads what is pending, puts what the limiter lets through; returns how many went out.
    fn poll(&mut self, now_ns: u64) -> u64;
    fn name(&self) -> &'static str;
    fn key(&self) -> &str;
    fn counts(&self) -> (u64, u64, u64);
    fn as_any(&self) -> &dyn Any;
}

impl<T: Topic> Export for TopicExport<T> {
    fn poll(&mut self, now_ns: u64) -> u64 {
        self.admitted.clear();
        let mut pending: Vec<T> = Vec::new();
        if let Err(e) = self.subscriber.for_each(|m| pending.push(*m)) {
            tracing::warn!("gateway: {e}");
        }
        let mut out = 0;
        for m in pending {
            self.read += 1;
            let h = m.header();
            if h.is_valid() {
                self.newest_valid = Some(m);
            }
            self.newest = Some(m);
            // a message never stamped is timed by its arrival
            let t = if h.timestamp_ns == 0 {
                now_ns
            } else {
                h.timestamp_ns
            };
            if !self.limiter.admit(t) {
                continue;
            }
            if self.keep_admitted {
                self.admitted.push(m);
            }
            let attachment = remote::Attachment::of(&m).to_bytes().to_vec();
            match self
                .publisher
                .put(m.to_bytes())
                .attachment(attachment)
                .wait()
            {
                Ok(()) => {
                    self.sent += 1;
                    out += 1;
                }
                Err(e) => {
                    self.failed += 1;
                    if self.failed.is_power_of_two() {
                        tracing::warn!(
                            "gateway: {} put failed ({} so far): {e}",
                            self.key,
                            self.failed
                        );
                    }
                }
            }
        }
        out
    }

    fn name(&self) -> &'static str {
        T::NAME
    }

    fn key(&self) -> &str {
        &self.key
    }

    fn counts(&self) -> (u64, u64, u64) {
        (self.read, self.sent, self.failed)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Builds the exports by visiting every message type; a never-exported one is skipped here,
/// whatever the plan says.
struct Builder<'a> {
    cell: &'a bus::Cell,
    session: &'a zenoh::Session,
    plan: &'a GatewayPlan,
    exports: Vec<Box<dyn Export>>,
    error: Option<GatewayError>,
}

impl TopicVisitor for Builder<'_> {
    fn visit<T: Topic>(&mut self) {
        if self.error.is_some() || !remote::exportable(T::NAME) {
            return;
        }
        let key = remote::topic_key(&self.plan.cell, T::NAME);
        let subscriber = match self.cell.subscriber::<T>() {
            Ok(s) => s,
            Err(e) => {
                self.error = Some(GatewayError::Bus(e.to_string()));
                return;
            }
        };
        // never block: a slow network loses samples, as a slow bus reader does
        let publisher = match self
            .session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Drop)
            .express(true)
            .wait()
        {
            Ok(p) => p,
            Err(e) => {
                self.error = Some(GatewayError::Zenoh(format!("publisher {key}: {e}")));
                return;
            }
        };
        self.exports.push(Box::new(TopicExport::<T> {
            subscriber,
            publisher,
            limiter: RateLimiter::new(self.plan.rate_of(T::NAME)),
            key,
            keep_admitted: self.plan.ros.is_some() && ROS_SOURCES.contains(&T::NAME),
            admitted: Vec::new(),
            newest: None,
            newest_valid: None,
            read: 0,
            sent: 0,
            failed: 0,
        }));
    }
}

/// What one [`Gateway::cycle`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CycleReport {
    /// Messages put on Zenoh.
    pub sent: u64,
    /// Queries answered (`@info` and commands).
    pub answered: u64,
}

/// The gateway of one cell: its Zenoh session, its exports, its token and queryables.
pub struct Gateway {
    plan: GatewayPlan,
    /// The ROS 2 view, when `[gateway.ros]` is on (undeclared before the session closes).
    ros: Option<RosPublisher>,
    session: zenoh::Session,
    exports: Vec<Box<dyn Export>>,
    _token: LivelinessToken,
    info: Queryable<FifoChannelHandler<Query>>,
    commands: Vec<(&'static str, Queryable<FifoChannelHandler<Query>>)>,
    checks: CommandChecks,
    operator: bus::Publisher<OperatorCommand>,
    goals: Option<bus::Publisher<Goal>>,
    pushes: Option<bus::Publisher<SimPush>>,
    host: String,
}

impl Gateway {
    /// Opens the gateway of `plan` on `cell` (opened as [`Process::Gateway`]): checks the
    /// interface, opens the Zenoh session with [`crate::acl::zenoh_config`], declares the
    /// exports, the token and the queryables, and, when `plan.ros` is set, the ROS 2 view
    /// ([`RosPublisher`], with the run's wall-clock offset [`wall_clock_offset`]).
    ///
    /// # Errors
    /// [`GatewayError`].
    pub fn open(plan: &GatewayPlan, cell: &bus::Cell) -> Result<Gateway, GatewayError> {
        plan.check_interface().map_err(GatewayError::Interface)?;
        let config = crate::acl::zenoh_config(plan).map_err(GatewayError::Zenoh)?;
        let session = zenoh::open(config)
            .wait()
            .map_err(zenoh_error("cannot open the session"))?;
        Gateway::on_session(plan, cell, session)
    }

    /// [`Gateway::open`] on a session opened already (tests).
    ///
    /// # Errors
    /// [`GatewayError`]; [`GatewayError::Ros`] when the ROS 2 view is on and cannot be built
    /// (no robot in the plan, one the view cannot describe) or declared.
    pub fn on_session(
        plan: &GatewayPlan,
        cell: &bus::Cell,
        session: zenoh::Session,
    ) -> Result<Gateway, GatewayError> {
        // the ROS view first: a view that cannot be built fails before anything is declared
        let view = match &plan.ros {
            Some(r) => Some(r.view(&plan.cell).map_err(GatewayError::Ros)?),
            None => None,
        };
        let mut b = Builder {
            cell,
            session: &session,
            plan,
            exports: Vec::new(),
            error: None,
        };
        visit_all(&mut b);
        if let Some(e) = b.error {
            return Err(e);
        }
        let exports = b.exports;
        let bus_error = |e: bus::PortError| GatewayError::Bus(e.to_string());
        let operator = cell.publisher::<OperatorCommand>().map_err(bus_error)?;
        let (goals, pushes) = if plan.allow_commands {
            (
                Some(cell.publisher::<Goal>().map_err(bus_error)?),
                Some(cell.publisher::<SimPush>().map_err(bus_error)?),
            )
        } else {
            (None, None)
        };
        let token = session
            .liveliness()
            .declare_token(remote::liveliness_key(&plan.cell))
            .wait()
            .map_err(zenoh_error("liveliness token"))?;
        let info = session
            .declare_queryable(remote::info_key(&plan.cell))
            .complete(true)
            .wait()
            .map_err(zenoh_error("@info queryable"))?;
        let mut commands = Vec::new();
        for topic in remote::COMMAND_TOPICS {
            let q = session
                .declare_queryable(remote::command_key(&plan.cell, topic))
                .complete(true)
                .wait()
                .map_err(zenoh_error("command queryable"))?;
            commands.push((topic, q));
        }
        let ros = match view {
            Some(view) => {
                let (offset_ns, _) = wall_clock_offset();
                let p = RosPublisher::declare(&session, view, offset_ns, bus::monotonic_ns())
                    .map_err(|e| GatewayError::Ros(e.to_string()))?;
                tracing::info!(
                    "gateway: ROS 2 view of cell \"{}\" on: node {}/{}, domain {}, {} topics",
                    plan.cell,
                    p.view().namespace(),
                    rosview::NODE_NAME,
                    p.view().settings().domain_id,
                    p.view().topics().len()
                );
                Some(p)
            }
            None => None,
        };
        Ok(Gateway {
            ros,
            checks: CommandChecks {
                cell: plan.cell.clone(),
                allow: plan.allow_commands,
                goal: plan.goal.clone(),
            },
            plan: plan.clone(),
            session,
            exports,
            _token: token,
            info,
            commands,
            operator,
            goals,
            pushes,
            host: crate::info::host_name(),
        })
    }

    /// The Zenoh session (its locators, its id).
    #[must_use]
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The keys of the topics it publishes, in [`bus::TOPICS`] order.
    #[must_use]
    pub fn keys(&self) -> Vec<&str> {
        self.exports.iter().map(|e| e.key()).collect()
    }

    /// Per exported topic: its name and the messages read from the bus, put on Zenoh, and
    /// whose put failed.
    #[must_use]
    pub fn counts(&self) -> Vec<(&'static str, u64, u64, u64)> {
        self.exports
            .iter()
            .map(|e| {
                let (r, s, f) = e.counts();
                (e.name(), r, s, f)
            })
            .collect()
    }

    /// The newest message of exported topic `T` read from the bus (`valid`: the newest
    /// marked valid).
    #[must_use]
    pub fn newest<T: Topic>(&self, valid: bool) -> Option<T> {
        self.exports.iter().find_map(|e| {
            let x = e.as_any().downcast_ref::<TopicExport<T>>()?;
            if valid { x.newest_valid } else { x.newest }
        })
    }

    /// One pass: every exported topic polled, then the queries answered. Call it every
    /// [`bus::CLIENT_POLL_MS`].
    pub fn cycle(&mut self) -> CycleReport {
        let now = bus::monotonic_ns();
        let mut report = CycleReport::default();
        for e in &mut self.exports {
            report.sent += e.poll(now);
        }
        self.ros_view();
        while let Ok(Some(q)) = self.info.try_recv() {
            self.answer_info(&q);
            report.answered += 1;
        }
        for k in 0..self.commands.len() {
            let topic = self.commands[k].0;
            while let Ok(Some(q)) = self.commands[k].1.try_recv() {
                self.answer_command(topic, &q);
                report.answered += 1;
            }
        }
        report
    }

    /// The ROS 2 view (`[gateway.ros]`, issue 17 point 4): the state, reference, wrench and
    /// status messages the exports' rate limiters admitted in this cycle, in their order, to
    /// the [`RosPublisher`] (which puts with congestion control *drop*: it never blocks). The
    /// ROS topics thus never go faster than the native view's; a refused message is counted
    /// by the publisher.
    fn ros_view(&mut self) {
        let Some(ros) = self.ros.as_mut() else {
            return;
        };
        for e in &self.exports {
            let any = e.as_any();
            // a refusal is counted and logged (once per kind) by the publisher
            if let Some(x) = any.downcast_ref::<TopicExport<RobotState>>() {
                for m in &x.admitted {
                    let _ = ros.on_state(m);
                }
            } else if let Some(x) = any.downcast_ref::<TopicExport<CompliantReference>>() {
                for m in &x.admitted {
                    let _ = ros.on_reference(m);
                }
            } else if let Some(x) = any.downcast_ref::<TopicExport<WrenchState>>() {
                for m in &x.admitted {
                    let _ = ros.on_wrench(m);
                }
            } else if let Some(x) = any.downcast_ref::<TopicExport<CellStatus>>() {
                for m in &x.admitted {
                    let _ = ros.on_status(m);
                }
            }
        }
    }

    /// The ROS 2 view's publisher, when `[gateway.ros]` is on.
    #[must_use]
    pub fn ros(&self) -> Option<&RosPublisher> {
        self.ros.as_ref()
    }

    /// What the ROS 2 view did, when it is on.
    #[must_use]
    pub fn ros_counters(&self) -> Option<&RosCounters> {
        self.ros.as_ref().map(RosPublisher::counters)
    }

    /// The ROS 2 view's counters in one line for the periodic log (`None`: the view is off):
    /// samples published per ROS topic and refusals per kind.
    #[must_use]
    pub fn ros_summary(&self) -> Option<String> {
        let ros = self.ros.as_ref()?;
        let c = ros.counters();
        let published: Vec<String> = ros
            .view()
            .topics()
            .iter()
            .map(|t| format!("{} {}", t.name, c.published(t.id)))
            .collect();
        let refused: Vec<String> = SkipKind::ALL
            .iter()
            .map(|&k| format!("{} {}", k.name(), c.skipped(k)))
            .collect();
        Some(format!(
            "ROS 2 view: published {}; refused {} ({})",
            published.join(", "),
            c.skipped_total(),
            refused.join(", ")
        ))
    }

    fn alive(&self) -> Vec<NodeInfo> {
        bus::Cell::alive_nodes_of(&self.plan.cell).unwrap_or_default()
    }

    fn answer_info(&self, q: &Query) {
        let mut info =
            crate::info::describe(&self.plan, &self.host, &self.alive(), self.ros.is_some());
        // this host's offset from CLOCK_MONOTONIC (the messages' stamps) to UTC, measured now:
        // a remote recorder turns the stamps into UTC with it (`cellctl --remote record`)
        let (offset_ns, uncertainty_ns) = wall_clock_offset();
        info["clock"] = serde_json::json!({
            "monotonic_to_utc_offset_ns": offset_ns,
            "uncertainty_ns": uncertainty_ns,
            "source": "CLOCK_REALTIME - CLOCK_MONOTONIC, read back to back when asked (best of 5)",
        });
        let text = info.to_string();
        if let Err(e) = q.reply(q.key_expr().clone(), text).wait() {
            tracing::warn!("gateway: @info reply: {e}");
        }
    }

    fn answer_command(&mut self, topic: &'static str, q: &Query) {
        let payload = q.payload().map(|p| p.to_bytes().into_owned());
        let attachment = q.attachment().map(|a| a.to_bytes().into_owned());
        let payload = payload.unwrap_or_default();
        let answer = self.command(topic, &payload, attachment.as_deref());
        let sent = match &answer {
            Ok(text) => {
                tracing::info!("gateway: remote {topic}: {text}");
                q.reply(q.key_expr().clone(), text.clone()).wait()
            }
            Err(text) => {
                tracing::info!("gateway: remote {topic} refused: {text}");
                q.reply_err(text.clone()).wait()
            }
        };
        if let Err(e) = sent {
            tracing::warn!("gateway: reply to {topic}: {e}");
        }
    }

    /// Decides a command on `topic` from its bytes, publishes it when accepted; `Ok` the
    /// reply's text, `Err` the refusal.
    fn command(
        &mut self,
        topic: &str,
        payload: &[u8],
        attachment: Option<&[u8]>,
    ) -> Result<String, String> {
        let cell = self.plan.cell.clone();
        let alive: Vec<Process> = self.alive().iter().filter_map(|n| n.process).collect();
        match topic {
            OperatorCommand::NAME => {
                let c = decode::<OperatorCommand>(payload, attachment)?;
                let (mut m, what) = accepted(self.checks.operator(&c, &alive))?;
                self.operator
                    .publish_stamped(&mut m, true)
                    .map_err(|e| format!("{what} not sent: {e}"))?;
                Ok(format!("{what} sent to cell \"{cell}\""))
            }
            Goal::NAME => {
                let g = decode::<Goal>(payload, attachment)?;
                let from = self.newest::<CompliantReference>(true).map(|r| r.goal);
                let (mut m, _) = accepted(self.checks.goal(&g, from.as_ref()))?;
                let Some(p) = self.goals.as_mut() else {
                    return Err(crate::commands::NOT_ALLOWED.to_string());
                };
                let sequence = p
                    .publish_stamped(&mut m, true)
                    .map_err(|e| format!("goal not sent: {e}"))?;
                Ok(format!(
                    "goal sent to cell \"{cell}\": over {} s (goal #{sequence} of the gateway)",
                    m.duration_s
                ))
            }
            SimPush::NAME => {
                let p = decode::<SimPush>(payload, attachment)?;
                let (mut m, _) = accepted(self.checks.push(&p, &alive))?;
                let Some(publisher) = self.pushes.as_mut() else {
                    return Err(crate::commands::NOT_ALLOWED.to_string());
                };
                publisher
                    .publish_stamped(&mut m, true)
                    .map_err(|e| format!("push not sent: {e}"))?;
                let (f, t) = (&m.wrench[..3], &m.wrench[3..]);
                Ok(format!(
                    "push sent to cell \"{cell}\": f = ({}, {}, {}) N, m = ({}, {}, {}) N m for {} \
                     s",
                    f[0], f[1], f[2], t[0], t[1], t[2], m.duration_s
                ))
            }
            other => Err(format!(
                "{other}: not a command topic (they are {})",
                remote::COMMAND_TOPICS.join(", ")
            )),
        }
    }
}

/// The run's wall-clock offset, `CLOCK_REALTIME - CLOCK_MONOTONIC` (ns), and its
/// uncertainty (ns): the wall clock (`SystemTime::now`) read between two readings of
/// `CLOCK_MONOTONIC` ([`bus::monotonic_ns`]), five times, the tightest pair kept (as
/// `cellctl record` measures its offset). The gateway measures it once at start, so that its
/// ROS stamps (`wall = monotonic + offset`) do not jump when NTP steps the clock.
#[must_use]
pub fn wall_clock_offset() -> (i64, u64) {
    let mut best = (0i64, u64::MAX);
    for _ in 0..5 {
        let before = bus::monotonic_ns();
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0i128, |d| i128::try_from(d.as_nanos()).unwrap_or(i128::MAX));
        let after = bus::monotonic_ns();
        let half = after.saturating_sub(before) / 2;
        if half < best.1 {
            let mid = i128::from(before) + i128::from(half);
            let offset =
                i64::try_from(wall - mid).unwrap_or(if wall > mid { i64::MAX } else { i64::MIN });
            best = (offset, half);
        }
    }
    best
}

fn accepted<T>(d: Decision<T>) -> Result<(T, String), String> {
    match d {
        Decision::Accept { message, what } => Ok((message, what)),
        Decision::Refuse(e) => Err(e),
    }
}

/// A command's message from its bytes, refused with the gateway's words.
fn decode<T: Topic>(payload: &[u8], attachment: Option<&[u8]>) -> Result<T, String> {
    remote::decode::<T>(payload, attachment).map_err(|e| {
        let why = match e {
            remote::DecodeError::MissingAttachment => {
                "no dqcell attachment (24 bytes: layout hash, sequence, timestamp) on the query"
                    .to_string()
            }
            remote::DecodeError::LayoutMismatch { theirs, ours } => format!(
                "the message's layout hash {} is not this gateway's {} (the sender and the \
                 gateway run different dqcell versions)",
                bus::format_hash(theirs),
                bus::format_hash(ours)
            ),
            remote::DecodeError::WrongLength { got, expected } => {
                format!("{got} payload bytes, one {} message is {expected}", T::NAME)
            }
        };
        format!("{} refused: {why}", T::NAME)
    })
}
