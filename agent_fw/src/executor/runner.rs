//! The macro runner: level 2's sans-IO state machine (DESIGN.md, "Interrupts").
//!
//! The caller feeds commands ([`MacroRunner::accept`], [`MacroRunner::interrupt`],
//! [`MacroRunner::control`], [`MacroRunner::link_lost`], [`MacroRunner::ack_result`])
//! and calls [`MacroRunner::step`] at its control rate with the time and pose; each
//! step does a bounded amount of work (at most one `nav_step`, one `nav_start` and
//! one `sense`) and returns the motor command, the primitive and, once per
//! macro-action, its result.
//!
//! Choices the contract leaves open, made here:
//! - A new command is taken only at a safe point (idle, waiting, holding, or between
//!   primitives where an interrupt would end at once); the running macro-action then
//!   ends as `Interrupted` (superseded). Mid-primitive it is refused as `Busy`.
//! - The senses listed at a node reached by navigation "directly follow" it: an
//!   interrupt, Stop or link loss takes effect only after them.
//! - An interrupted macro-action is reported `Interrupted` even if its last
//!   primitive completed (DESIGN.md: "reports its result (marked interrupted)");
//!   a failure stays `Failed`.
//! - A sense that finds an edge the path has still to drive blocked ends the
//!   macro-action as `Succeeded` after the remaining senses at that node (the base
//!   replans with the observation).
//! - A full observation buffer ends the macro-action as `Interrupted` at the node,
//!   before the sense that would not fit (never dropped silently).
//! - A command whose first node is the agent's node by id, while the pose is outside
//!   that node's goal region (after a failed navigation), first drives back to it.
//! - A lost pose estimate ([`MacroRunner::estimator_lost`]) stops a driven
//!   macro-action at once, mid-primitive (driving on a pose nobody trusts is the
//!   danger, unlike a lost link): the robot holds, navigation is cancelled and
//!   restarted toward the same goal when the estimate recovers. Lost for
//!   [`ExecutorConfig::estimator_grace_ms`], the macro-action fails with
//!   `EstimatorUnhealthy` (no edge: the road is not to blame) and the base
//!   replans. A Wait needs no pose and runs on.
//! - Each result is emitted once; it is emitted again only on a duplicate command
//!   or after [`MacroRunner::restore`], and kept until [`MacroRunner::ack_result`].

use heapless::Vec;
use shared_msgs::geo::LocalFrame;
use shared_msgs::{
    AgentState, CommandId, Control, ControlKind, Failure, FailureReason, Interrupt, MacroAction,
    MacroKind, MacroResult, NodeId, Observation, Outcome, PrimitiveKind,
};

use super::expand::{Cursor, Expansion, Next};
use super::goal_adjust::GoalAttempts;
use super::persist::{PERSIST_RECENT_COMMANDS, PersistedState};
use super::result::ResultFolder;
use super::{ExecutorConfig, MAX_PENDING_RESULTS, NODE_UNKNOWN, RECENT_COMMANDS, Reject};
use crate::primitives::Primitives;
use crate::types::{MotorCommand, NavFailure, NavStatus, Pose};

/// Phase changes one step may chain (navigation reached → boundary → next primitive).
const MAX_TRANSITIONS_PER_STEP: usize = 3;

/// What one [`MacroRunner::step`] hands back.
#[derive(Clone, Debug, PartialEq)]
pub struct RunnerOutput {
    /// Apply this to the motors (`MotorCommand::STOP` whenever not driving).
    pub motor: MotorCommand,
    /// The primitive being executed (`Idle` when no macro-action runs, `Hold` when
    /// one is paused by Stop or link loss).
    pub primitive: PrimitiveKind,
    /// A result to send to the base (reliable class).
    pub result: Option<MacroResult>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum RunnerPhase {
    Navigating,
    /// At a node, between primitives.
    Boundary,
    Waiting {
        until_ms: u64,
    },
}

/// The outcome of advancing the active macro-action.
enum Tick {
    Emit(MotorCommand, PrimitiveKind),
    End(Outcome, Option<Failure>),
}

/// Failed navigation attempts, by kind, and the goal-adjustment retries they led to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NavCounts {
    pub no_path: u32,
    pub stalled: u32,
    pub timeout: u32,
    /// Attempts retried at an alternative goal.
    pub retries: u32,
}

impl NavCounts {
    /// Adds `other`'s counts (saturating).
    pub fn add(&mut self, other: NavCounts) {
        self.no_path = self.no_path.saturating_add(other.no_path);
        self.stalled = self.stalled.saturating_add(other.stalled);
        self.timeout = self.timeout.saturating_add(other.timeout);
        self.retries = self.retries.saturating_add(other.retries);
    }
}

#[derive(Clone, Debug)]
struct Active {
    plan: Expansion,
    cursor: Cursor,
    phase: RunnerPhase,
    attempts: GoalAttempts,
    /// The agent reached `cursor.node` by navigation: the senses there directly follow.
    arrival: bool,
    /// An interrupt for this command was received.
    interrupted: bool,
    /// A sense found an edge the path still has to drive blocked.
    path_blocked: bool,
    /// Failed navigation attempts of this macro-action so far.
    nav: NavCounts,
    /// The agent is at the path's first node by id but not within its goal region
    /// (e.g. after a failed navigation): drive there first.
    reach_start: bool,
    /// Navigation was cancelled by a lost estimate; restarted when it recovers.
    nav_paused: bool,
    folder: ResultFolder,
}

impl Active {
    /// The primitive after the cursor.
    fn next(&self) -> Next {
        match self.plan.node(0) {
            Some(first) if self.reach_start => Next::Navigate {
                index: 0,
                goal: first.goal,
            },
            _ => self.plan.next(self.cursor),
        }
    }

    /// Whether an interrupt would end the macro-action at once.
    fn at_safe_point(&self) -> bool {
        match self.phase {
            RunnerPhase::Navigating => false,
            RunnerPhase::Waiting { .. } => true,
            RunnerPhase::Boundary => !(self.arrival && matches!(self.next(), Next::Sense(_))),
        }
    }

    fn kind(&self) -> PrimitiveKind {
        match self.phase {
            RunnerPhase::Navigating => PrimitiveKind::Navigate,
            RunnerPhase::Waiting { .. } => PrimitiveKind::Wait,
            RunnerPhase::Boundary => PrimitiveKind::Hold,
        }
    }

    fn path_still_drives(&self, edge: shared_msgs::EdgeId) -> bool {
        let later = self.cursor.node.saturating_add(1);
        self.plan
            .nodes
            .iter()
            .skip(later)
            .any(|n| n.via == Some(edge))
    }

    /// A step while the pose estimate is lost (since `since_ms`): stop now,
    /// cancel navigation, and give up after the grace period.
    fn estimator_hold<P: Primitives>(
        &mut self,
        now_ms: u64,
        since_ms: u64,
        prims: &mut P,
        cfg: &ExecutorConfig,
    ) -> Tick {
        if self.phase == RunnerPhase::Navigating && !self.nav_paused {
            prims.nav_cancel();
            self.nav_paused = true;
        }
        if now_ms.saturating_sub(since_ms) >= cfg.estimator_grace_ms {
            Tick::End(
                Outcome::Failed,
                Some(Failure {
                    reason: FailureReason::EstimatorUnhealthy,
                    edge: None,
                }),
            )
        } else if self.interrupted {
            Tick::End(Outcome::Interrupted, None)
        } else {
            Tick::Emit(MotorCommand::STOP, PrimitiveKind::Hold)
        }
    }

    /// The estimate is back: a navigation it paused starts again toward the
    /// goal of the current attempt.
    fn resume_after_estimator_hold<P: Primitives>(
        &mut self,
        now_ms: u64,
        pose: &Pose,
        prims: &mut P,
        cfg: &ExecutorConfig,
    ) {
        if !core::mem::take(&mut self.nav_paused) || self.phase != RunnerPhase::Navigating {
            return;
        }
        let goal = match self.next_goal_of_cursor() {
            Some(base) => self.attempts.goal(base, cfg.goal_offset_m).unwrap_or(base),
            None => return,
        };
        prims.nav_start(now_ms, pose, goal, cfg.goal_radius_m);
    }

    /// The goal region centre the running navigation drives to.
    fn next_goal_of_cursor(&self) -> Option<shared_msgs::Enu> {
        self.plan.node(self.cursor.node).map(|n| n.goal)
    }

    #[allow(clippy::too_many_arguments)]
    fn advance<P: Primitives>(
        &mut self,
        now_ms: u64,
        pose: &Pose,
        prims: &mut P,
        cfg: &ExecutorConfig,
        hold: bool,
        node: &mut Option<NodeId>,
        dirty: &mut bool,
    ) -> Tick {
        for _ in 0..MAX_TRANSITIONS_PER_STEP {
            match self.phase {
                RunnerPhase::Waiting { until_ms } => {
                    return if self.interrupted {
                        Tick::End(Outcome::Interrupted, None)
                    } else if now_ms >= until_ms {
                        Tick::End(Outcome::Succeeded, None)
                    } else {
                        Tick::Emit(MotorCommand::STOP, PrimitiveKind::Wait)
                    };
                }
                RunnerPhase::Navigating => {
                    let Some(target) = self.plan.node(self.cursor.node) else {
                        return Tick::End(Outcome::Succeeded, None);
                    };
                    match prims.nav_step(now_ms, pose) {
                        NavStatus::Driving(cmd) => return Tick::Emit(cmd, PrimitiveKind::Navigate),
                        NavStatus::Reached => {
                            *node = Some(target.node);
                            *dirty = true;
                            self.arrival = true;
                            self.phase = RunnerPhase::Boundary;
                        }
                        NavStatus::Failed(f) => {
                            let n = &mut self.nav;
                            let count = match f {
                                NavFailure::NoPath => &mut n.no_path,
                                NavFailure::Stalled => &mut n.stalled,
                                NavFailure::Timeout => &mut n.timeout,
                            };
                            *count = count.saturating_add(1);
                            let retry = if self.attempts.fail(f) {
                                self.attempts.goal(target.goal, cfg.goal_offset_m)
                            } else {
                                None
                            };
                            return match retry {
                                Some(goal) => {
                                    self.nav.retries = self.nav.retries.saturating_add(1);
                                    prims.nav_start(now_ms, pose, goal, cfg.goal_radius_m);
                                    Tick::Emit(MotorCommand::STOP, PrimitiveKind::Navigate)
                                }
                                None => Tick::End(
                                    Outcome::Failed,
                                    Some(Failure {
                                        reason: self.attempts.failure_reason(),
                                        edge: target.via,
                                    }),
                                ),
                            };
                        }
                    }
                }
                RunnerPhase::Boundary => {
                    let next = self.next();
                    let is_sense = matches!(next, Next::Sense(_));
                    if self.path_blocked && !is_sense {
                        return Tick::End(Outcome::Succeeded, None);
                    }
                    if !(self.arrival && is_sense) {
                        if self.interrupted {
                            return Tick::End(Outcome::Interrupted, None);
                        }
                        if hold && next != Next::Done {
                            return Tick::Emit(MotorCommand::STOP, PrimitiveKind::Hold);
                        }
                    }
                    return match next {
                        Next::Done => Tick::End(Outcome::Succeeded, None),
                        Next::Sense(sp) => {
                            if self.folder.is_full() {
                                return Tick::End(Outcome::Interrupted, None);
                            }
                            let traversable = prims.sense(pose, sp.probe);
                            // Not full (checked above), so the observation is kept.
                            let _ = self.folder.observe(Observation {
                                edge: sp.edge,
                                traversable,
                            });
                            *dirty = true;
                            self.cursor.sense = self.cursor.sense.saturating_add(1);
                            if !traversable && self.path_still_drives(sp.edge) {
                                self.path_blocked = true;
                            }
                            Tick::Emit(MotorCommand::STOP, PrimitiveKind::Sense)
                        }
                        Next::Navigate { index, goal } => {
                            self.arrival = false;
                            self.reach_start = false;
                            self.cursor = Cursor {
                                node: index,
                                sense: 0,
                            };
                            self.attempts = GoalAttempts::new();
                            self.phase = RunnerPhase::Navigating;
                            prims.nav_start(now_ms, pose, goal, cfg.goal_radius_m);
                            Tick::Emit(MotorCommand::STOP, PrimitiveKind::Navigate)
                        }
                    };
                }
            }
        }
        Tick::Emit(MotorCommand::STOP, self.kind())
    }
}

#[derive(Clone, Debug, PartialEq)]
struct PendingResult {
    result: MacroResult,
    /// To be emitted by the next step.
    due: bool,
}

/// The level-2 macro-action runner (see the module documentation).
#[derive(Clone, Debug)]
pub struct MacroRunner {
    cfg: ExecutorConfig,
    node: Option<NodeId>,
    last_command: Option<CommandId>,
    recent: Vec<CommandId, RECENT_COMMANDS>,
    active: Option<Active>,
    pending: Vec<PendingResult, MAX_PENDING_RESULTS>,
    /// A one-shot refusal for lack of result slots (`Reject::Backlog`).
    refusal: Option<MacroResult>,
    stop_requested: bool,
    link_hold: bool,
    link_lost: bool,
    /// Since when the pose estimate is lost (`None`: usable).
    estimator_lost_since: Option<u64>,
    abort_requested: bool,
    last_primitive: PrimitiveKind,
    dirty: bool,
    /// An interrupt that arrived before the command it names (the base sends a
    /// command and then its interrupt, but a re-send after a Hello, or a lost
    /// and retransmitted frame, can deliver them the other way round): applied
    /// the moment that command is accepted, so a re-sent Wait never runs to
    /// its cap. One slot: a later early interrupt replaces it, and accepting
    /// any newer command drops it.
    early_interrupt: Option<Interrupt>,
    /// Failed navigation attempts of the finished macro-actions.
    nav_counts: NavCounts,
}

impl MacroRunner {
    /// A runner that does not know its node yet: the first command is accepted when
    /// the pose is within the goal radius of its path's first node.
    pub fn new(cfg: ExecutorConfig) -> Self {
        MacroRunner {
            cfg,
            node: None,
            last_command: None,
            recent: Vec::new(),
            active: None,
            pending: Vec::new(),
            refusal: None,
            stop_requested: false,
            link_hold: false,
            link_lost: false,
            estimator_lost_since: None,
            abort_requested: false,
            last_primitive: PrimitiveKind::Idle,
            dirty: false,
            early_interrupt: None,
            nav_counts: NavCounts::default(),
        }
    }

    /// Failed navigation attempts since boot, the running macro-action's included.
    pub fn nav_counts(&self) -> NavCounts {
        let mut n = self.nav_counts;
        if let Some(a) = &self.active {
            n.add(a.nav);
        }
        n
    }

    pub fn config(&self) -> &ExecutorConfig {
        &self.cfg
    }

    /// The node the agent last reached or was placed at.
    pub fn current_node(&self) -> Option<NodeId> {
        self.node
    }

    /// Places the agent at a node (e.g. the mission start from the agent's config).
    pub fn set_node(&mut self, node: NodeId) {
        if self.node != Some(node) {
            self.node = Some(node);
            self.dirty = true;
        }
    }

    /// For Hello: `None` while the agent does not know its node.
    pub fn state(&self) -> Option<AgentState> {
        self.node.map(|node| AgentState {
            node,
            last_command: self.last_command,
            pending_result: self.pending.first().map(|p| p.result.clone()),
        })
    }

    /// The primitive of the last step (for telemetry).
    pub fn primitive(&self) -> PrimitiveKind {
        self.last_primitive
    }

    /// The running command, if any.
    pub fn active_command(&self) -> Option<CommandId> {
        self.active.as_ref().map(|a| a.plan.command)
    }

    /// Index into the running path of the node being driven to (or stood at), for telemetry.
    pub fn path_index(&self) -> u8 {
        self.active
            .as_ref()
            .map_or(0, |a| u8::try_from(a.cursor.node).unwrap_or(u8::MAX))
    }

    /// Results awaiting acknowledgement, oldest first.
    pub fn pending_results(&self) -> impl Iterator<Item = &MacroResult> {
        self.pending.iter().map(|p| &p.result)
    }

    /// Whether the durable state changed since [`Self::clear_dirty`].
    pub fn is_dirty(&self) -> bool {
        self.dirty
    }

    /// Call after writing [`Self::persisted`] to the NV store.
    pub fn clear_dirty(&mut self) {
        self.dirty = false;
    }

    /// The durable state now.
    pub fn persisted(&self) -> PersistedState {
        let running = self.active.as_ref().map(|a| {
            a.folder.fold(
                a.folder.last_ms(),
                Outcome::Interrupted,
                self.final_node(),
                None,
            )
        });
        let mut pending = Vec::new();
        for p in self.pending.iter() {
            // Same capacity on both sides.
            let _ = pending.push(p.result.clone());
        }
        let mut recent_commands = Vec::new();
        let skip = self.recent.len().saturating_sub(PERSIST_RECENT_COMMANDS);
        for c in self.recent.iter().skip(skip) {
            let _ = recent_commands.push(*c);
        }
        PersistedState {
            node: self.node,
            last_command: self.last_command,
            recent_commands,
            running,
            pending,
        }
    }

    /// Restores the durable state after boot. Pending results are re-reported by the
    /// next steps; a macro-action that was running at the reboot becomes a pending
    /// `Interrupted` result at the last node reached, with its observations so far.
    pub fn restore(&mut self, state: PersistedState) {
        self.node = state.node;
        self.last_command = state.last_command;
        self.recent.clear();
        for c in state.recent_commands {
            let _ = self.recent.push(c);
        }
        self.active = None;
        self.refusal = None;
        self.stop_requested = false;
        self.link_hold = false;
        self.abort_requested = false;
        self.last_primitive = PrimitiveKind::Idle;
        self.pending.clear();
        for result in state.pending {
            let _ = self.pending.push(PendingResult { result, due: true });
        }
        self.dirty = false;
        if let Some(result) = state.running
            && !self
                .pending
                .iter()
                .any(|p| p.result.command == result.command)
        {
            self.queue_result(result);
        }
        // Everything the record names must deduplicate, whatever the record kept.
        let mut named = [None; MAX_PENDING_RESULTS + 1];
        for (slot, p) in named.iter_mut().zip(self.pending.iter()) {
            *slot = Some(p.result.command);
        }
        if let Some(slot) = named.last_mut() {
            *slot = self.last_command;
        }
        for c in named.into_iter().flatten() {
            if !self.recent.contains(&c) {
                self.remember(c);
            }
        }
    }

    /// The base acknowledged the result of `command`; `false` if none was pending.
    pub fn ack_result(&mut self, command: CommandId) -> bool {
        let before = self.pending.len();
        self.pending.retain(|p| p.result.command != command);
        let removed = self.pending.len() != before;
        self.dirty |= removed;
        removed
    }

    /// Takes a macro-action (see [`Reject`] for what is refused and what is reported).
    pub fn accept(
        &mut self,
        now_ms: u64,
        action: &MacroAction,
        frame: &LocalFrame,
        pose: &Pose,
    ) -> Result<(), Reject> {
        let command = action.command;
        if self.recent.contains(&command) {
            for p in self.pending.iter_mut() {
                if p.result.command == command {
                    p.due = true;
                }
            }
            if self.active_command() == Some(command) {
                // The base re-sent the running command: that confirms it (link loss, Stop).
                self.stop_requested = false;
                self.link_hold = false;
            }
            return Err(Reject::Duplicate(command));
        }
        if self.free_slots() == 0 {
            self.refusal = Some(self.refusal_of(action));
            return Err(Reject::Backlog);
        }
        let verdict = self.check(action, frame, pose);
        self.remember(command);
        match verdict {
            Err(reject) => {
                let result = self.refusal_of(action);
                self.queue_result(result);
                Err(reject)
            }
            Ok(plan) => {
                if self.active.is_some() {
                    self.finish(now_ms, Outcome::Interrupted, None);
                }
                self.start(now_ms, plan, pose);
                match self.early_interrupt.take() {
                    Some(i) if i.command == command => self.interrupt(now_ms, &i),
                    // It names a command still to come: keep it.
                    Some(i) if i.command.0 > command.0 => self.early_interrupt = Some(i),
                    _ => {}
                }
                Ok(())
            }
        }
    }

    /// An interrupt from the base; ignored unless it names the running command with
    /// its epoch or a newer one. One that names a command this agent has not
    /// received yet is held until that command arrives (see `early_interrupt`).
    pub fn interrupt(&mut self, now_ms: u64, interrupt: &Interrupt) {
        let running = self.active.as_ref().map(|a| a.plan.command);
        if running != Some(interrupt.command) {
            if !self.recent.contains(&interrupt.command)
                && self.last_command.is_none_or(|c| interrupt.command.0 > c.0)
            {
                self.early_interrupt = Some(*interrupt);
            }
            return;
        }
        let Some(a) = self.active.as_mut() else {
            return;
        };
        if interrupt.epoch < a.plan.epoch {
            return;
        }
        a.interrupted = true;
        if a.at_safe_point() {
            self.finish(now_ms, Outcome::Interrupted, None);
        }
    }

    /// Operator control: Stop (finish the current primitive, then hold), Resume, Abort
    /// (stop now; the running macro-action fails with `Aborted` at the next step).
    pub fn control(&mut self, control: Control) {
        match control.kind {
            ControlKind::Stop => self.stop_requested = self.active.is_some(),
            ControlKind::Resume => {
                self.stop_requested = false;
                self.link_hold = false;
            }
            ControlKind::Abort => self.abort_requested = self.active.is_some(),
        }
    }

    /// The link state from the session. Losing it holds the running macro-action
    /// after its current primitive until the base re-sends it or sends Resume.
    pub fn link_lost(&mut self, lost: bool) {
        self.link_lost = lost;
        if lost && self.active.is_some() {
            self.link_hold = true;
        }
    }

    /// The estimator's verdict, every control tick: `true` while its health is
    /// `Lost` (see the module documentation for what the runner does then).
    pub fn estimator_lost(&mut self, now_ms: u64, lost: bool) {
        match (lost, self.estimator_lost_since) {
            (true, None) => self.estimator_lost_since = Some(now_ms),
            (false, Some(_)) => self.estimator_lost_since = None,
            _ => {}
        }
    }

    /// Whether the link was last reported lost.
    pub fn is_link_lost(&self) -> bool {
        self.link_lost
    }

    /// One control tick.
    pub fn step<P: Primitives>(&mut self, now_ms: u64, pose: &Pose, prims: &mut P) -> RunnerOutput {
        let mut motor = MotorCommand::STOP;
        let mut primitive = PrimitiveKind::Idle;
        let hold = self.stop_requested || self.link_hold;
        let mut ending = None;
        if let Some(a) = self.active.as_mut() {
            a.folder.tick(now_ms, pose, self.cfg.max_pose_jump_m);
            let tick = if self.abort_requested {
                if a.phase == RunnerPhase::Navigating {
                    prims.nav_cancel();
                }
                Tick::End(
                    Outcome::Failed,
                    Some(Failure {
                        reason: FailureReason::Aborted,
                        edge: None,
                    }),
                )
            } else if let Some(since) = self.estimator_lost_since
                && !matches!(a.phase, RunnerPhase::Waiting { .. })
            {
                a.estimator_hold(now_ms, since, prims, &self.cfg)
            } else {
                a.resume_after_estimator_hold(now_ms, pose, prims, &self.cfg);
                a.advance(
                    now_ms,
                    pose,
                    prims,
                    &self.cfg,
                    hold,
                    &mut self.node,
                    &mut self.dirty,
                )
            };
            match tick {
                Tick::Emit(m, kind) => {
                    a.folder
                        .set_holding(matches!(kind, PrimitiveKind::Wait | PrimitiveKind::Hold));
                    motor = m;
                    primitive = kind;
                }
                Tick::End(outcome, failure) => ending = Some((outcome, failure)),
            }
        }
        if let Some((outcome, failure)) = ending {
            self.finish(now_ms, outcome, failure);
        }
        self.abort_requested = false;
        self.last_primitive = primitive;
        RunnerOutput {
            motor,
            primitive,
            result: self.take_due(),
        }
    }

    /// The `InvalidCommand` result of a refused command.
    fn refusal_of(&self, action: &MacroAction) -> MacroResult {
        MacroResult {
            command: action.command,
            epoch: action.epoch,
            outcome: Outcome::Failed,
            final_node: self.final_node(),
            observations: Vec::new(),
            elapsed_ms: 0,
            waited_ms: 0,
            distance_dm: 0,
            failure: Some(Failure {
                reason: FailureReason::InvalidCommand,
                edge: None,
            }),
        }
    }

    fn final_node(&self) -> NodeId {
        self.node.unwrap_or(NODE_UNKNOWN)
    }

    /// Result slots not yet promised: the running macro-action holds one.
    fn free_slots(&self) -> usize {
        MAX_PENDING_RESULTS
            .saturating_sub(self.pending.len())
            .saturating_sub(usize::from(self.active.is_some()))
    }

    fn check(
        &self,
        action: &MacroAction,
        frame: &LocalFrame,
        pose: &Pose,
    ) -> Result<Expansion, Reject> {
        if let Some(a) = self.active.as_ref()
            && !a.at_safe_point()
        {
            return Err(Reject::Busy {
                active: a.plan.command,
            });
        }
        let plan = Expansion::expand(action, frame, &self.cfg)?;
        if let Some(first) = plan.nodes.first() {
            let here = self.node == Some(first.node);
            if !here && !self.near(pose, first.goal) {
                return Err(Reject::NotAtStart { first: first.node });
            }
        }
        Ok(plan)
    }

    /// Whether the pose is inside the goal region around `goal` (a NaN pose is not).
    fn near(&self, pose: &Pose, goal: shared_msgs::Enu) -> bool {
        libm::hypotf(pose.x - goal.e, pose.y - goal.n) <= self.cfg.goal_radius_m
    }

    fn start(&mut self, now_ms: u64, plan: Expansion, pose: &Pose) {
        let mut reach_start = false;
        if let Some(first) = plan.nodes.first() {
            self.node = Some(first.node);
            reach_start = !self.near(pose, first.goal);
        }
        let mut folder = ResultFolder::new(plan.command, plan.epoch, now_ms, pose);
        let plan_is_driven = plan.kind != MacroKind::Wait;
        let phase = if plan.kind == MacroKind::Wait {
            folder.set_holding(true);
            RunnerPhase::Waiting {
                until_ms: now_ms.saturating_add(u64::from(plan.wait_ms)),
            }
        } else {
            RunnerPhase::Boundary
        };
        self.last_command = Some(plan.command);
        self.active = Some(Active {
            plan,
            cursor: Cursor::default(),
            phase,
            attempts: GoalAttempts::new(),
            arrival: false,
            interrupted: false,
            path_blocked: false,
            nav: NavCounts::default(),
            reach_start: reach_start && plan_is_driven,
            nav_paused: false,
            folder,
        });
        self.stop_requested = false;
        self.link_hold = false;
        self.abort_requested = false;
        self.dirty = true;
    }

    /// Ends the running macro-action; an honoured interrupt marks a non-failure as interrupted.
    fn finish(&mut self, now_ms: u64, outcome: Outcome, failure: Option<Failure>) {
        let Some(a) = self.active.take() else {
            return;
        };
        self.nav_counts.add(a.nav);
        let outcome = if a.interrupted && outcome == Outcome::Succeeded {
            Outcome::Interrupted
        } else {
            outcome
        };
        let result = a.folder.fold(now_ms, outcome, self.final_node(), failure);
        self.queue_result(result);
    }

    fn queue_result(&mut self, result: MacroResult) {
        if self.pending.is_full() {
            // Unreachable: `accept` admits a command only with a free slot for it
            // (`free_slots`). Kept so no input sequence can drop the newest result.
            self.pending.remove(0);
        }
        let _ = self.pending.push(PendingResult { result, due: true });
        self.dirty = true;
    }

    fn take_due(&mut self) -> Option<MacroResult> {
        if let Some(r) = self.refusal.take() {
            return Some(r);
        }
        let p = self.pending.iter_mut().find(|p| p.due)?;
        p.due = false;
        Some(p.result.clone())
    }

    fn remember(&mut self, command: CommandId) {
        if self.recent.is_full() {
            self.recent.remove(0);
        }
        let _ = self.recent.push(command);
        self.dirty = true;
    }
}
