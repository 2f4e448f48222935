# Default alignment rules: the paper's misalignment -> scoped-update mapping
# (section 3.3, table 1). Factors are DSL expressions over the active contract
# (`active.*`), later stages (`downstream.*`), the evidence packet and the
# memory cues the monitor attaches (`memory.*`). Rows are tried top to bottom;
# the first whose conditions all hold fires (`hit_policy: first`). A condition
# is `true`, `false`, `-` (don't care) or a threshold such as `< 0.35`, or
# one the costs below set (`>= promote`; src/rules/costs.rs, docs/belief.md).
version: 1
name: default
hit_policy: first

# What each mistake costs, relative to each other. A promotion on the layer's
# own evidence needs the stage belief at `promote` = early / (early + late);
# a claim is taken at `accept` = missed / (missed + false_rejection); an
# executor at least `trusted` (= promote) reliable is waited for while it
# walks. Chosen on the fault study's train split (docs/belief.md, "Trust").
costs:
  early_promotion: 3
  late_promotion: 1
  false_rejection: 1
  missed_fault: 1

factors:
  handoff_met:
    expr: active.handoff
    doc: The active stage's handoff condition holds on live evidence.
  terminal:
    expr: active.terminal
    doc: The active stage is the stop stage.
  downstream_supported:
    expr: downstream.expected
    doc: A later stage's expected evidence already holds (stage-lock candidate).
  supported_past_exit:
    expr: downstream.past_exit
    doc: That later stage lies past an exit not yet made, out of a room of a kind the route enters again ("exit the bedroom ... into the bedroom"); being in such a room says nothing for it.
  suffix_contradicted:
    expr: contradiction
    doc: A live cue contradicts an assumption of the remaining plan.
  prefix_valid:
    expr: memory.prefix_valid
    doc: Completed stages are still consistent with what is observed.
  room_lost:
    expr: active.room_lost
    doc: The active stage expects the room the stage before it entered, and the agent is in neither; that room is part of what failed.
  executor_fitness:
    expr: fitness
    doc: The monitor's estimate of how well the executor suits the stage.
  carrier_compatible:
    expr: active.carrier_ok
    doc: The current executor is one of the stage's carriers.
  alternative_carrier:
    expr: active.has_alternative
    doc: Another compatible carrier exists.
  executor_stopped:
    expr: executor.status == succeeded or executor.status == failed or executor.status == blocked
    doc: The executor ended its own loop.
  executor_finished:
    expr: executor.status == succeeded or executor.status == failed
    doc: The executor ended its own loop having run its course (a claim or a failure); not `blocked`, which says it could not carry the stage out at all.
  executor_succeeded:
    expr: executor.status == succeeded
    doc: The executor reports its subtask done (a claim, checked against the handoff).
  executor_acted:
    expr: not (executor.steps == 0)
    doc: The stage's executor has acted since it was started on the stage (true where the packet gives no executor steps, so a host that does not report them is not held back).
  executor_settled:
    expr: executor.steps >= 10
    doc: The executor has run long enough to be judged (no transfer ping-pong).
  already_transferred:
    expr: memory.stage_transfers >= 1
    doc: The stage has been handed to another carrier already; another unfitness transfer would ping-pong.
  can_refine:
    expr: active.can_refine
    doc: The contract has a sharper evidence requirement not yet applied.
  expected_seen:
    expr: active.expected
    doc: The stage's expected evidence is in view.
  grounding_uncertain:
    expr: uncertainty
    doc: Ambiguity of the current grounding.
  stage_failures:
    expr: memory.stage_failures
    doc: Failures recorded for the active stage (its carriers ending short).
  executor_trust:
    expr: executor.trust
    doc: The trust in the executor, the posterior probability that its reports are true (its schema prior, or the host's calibration, moved by what later evidence said of its reports).
  belief_done:
    expr: active.done_p
    doc: The stage belief's probability that the active stage is done (a later stage is in progress), from the distance walked for a stage of its kind and the evidence; 1 without a belief.
  target_unseen:
    expr: active.target_unseen
    doc: Perception has nothing on the active stage's target (no tracked anchor, not the current region), so its handoff can be neither supported nor contradicted.

rows:
  - id: complete_at_endpoint
    when: { terminal: true, handoff_met: true }
    update: complete
    explain: "endpoint evidence for {active} holds; stop"

  - id: handoff
    when: { terminal: false, handoff_met: true, executor_acted: true, belief_done: ">= promote" }
    update: { promote: next }
    explain: "handoff of {active} holds and the stage belief, {executor}'s reports weighed by its trust, makes the stage done (p {belief_done}); advance to {target}"

  - id: handoff_over_untrusted
    when: { terminal: false, handoff_met: true, executor_acted: true, executor_trust: "< trusted" }
    update: { promote: next }
    explain: "handoff of {active} holds, and {executor} is not trusted enough (trust {executor_trust}) for its walking on to outweigh it; advance to {target}"

  - id: unobservable_endpoint
    when: { terminal: true, handoff_met: false, executor_stopped: true, target_unseen: true, stage_failures: ">= 2", room_lost: false }
    update: complete
    explain: "{executor} ended at {active} and the stage has failed twice without perception ever reporting its target: the search is exhausted, there is no evidence to wait for, and the completed route is the best support for stopping here (not outside the room the route entered: there the room-lost repair goes back)"

  - id: repeated_claim_handoff
    when: { terminal: false, handoff_met: false, executor_succeeded: true, stage_failures: ">= 2" }
    update: { promote: next }
    explain: "{executor} claims {active} done again after two failures to ground it; a third pass of the same search would meet the same evidence, so advance on the executor's word (an unsupported handoff unless the truth says otherwise) rather than repair into the loop"

  - id: suffix_repair_room_lost
    when: { suffix_contradicted: true, prefix_valid: true, room_lost: true }
    update: { repair: suffix_from_previous }
    explain: "a live cue contradicts the plan at {active}, and the agent is not in the room the stage before it entered: that room is part of what failed; repair the suffix from {target}"

  - id: suffix_repair
    when: { suffix_contradicted: true, prefix_valid: true }
    update: { repair: suffix }
    explain: "a live cue contradicts the plan from {active} on, while the completed prefix still holds; repair only the suffix"

  - id: global_repair
    when: { suffix_contradicted: true, prefix_valid: false }
    update: { repair: global }
    explain: "the contradiction also invalidates completed stages; replan the whole workflow"

  - id: repeated_endpoint_claim
    when: { terminal: true, handoff_met: false, executor_succeeded: true, stage_failures: ">= 1" }
    update: complete
    explain: "{executor} claims arrival at {active} again after a failure to ground it (the first claim was refined or handed on); a third pass would stop where this one did, so stop on the executor's word (an unsupported stop unless the truth says otherwise)"

  - id: claim_taken
    when: { terminal: false, executor_succeeded: true, executor_trust: ">= trusted", belief_done: ">= accept" }
    update: { promote: next }
    explain: "{executor}, trusted (trust {executor_trust}), claims {active} done, and the stage belief with its claim makes it more likely done than the costs of doubting it allow (p {belief_done}); advance to {target}"

  - id: stage_lock
    when: { handoff_met: false, downstream_supported: true, supported_past_exit: false, belief_done: ">= promote", executor_trust: "< trusted" }
    update: { promote: supported }
    explain: "evidence for a later stage ({target}) is already grounded while {active} is still active, the stage belief agrees that {active} is done (p {belief_done}; 1 without a belief), and {executor} is not trusted enough (trust {executor_trust}) to be the one that knows; promote the frontier"

  - id: wrong_carrier
    when: { carrier_compatible: false, alternative_carrier: true }
    update: transfer
    explain: "{executor} is not a carrier of {active}; transfer the stage to {target}"

  - id: executor_unfit
    when: { executor_fitness: "< 0.35", alternative_carrier: true, executor_settled: true, already_transferred: false }
    update: transfer
    explain: "{executor} fits {active} poorly (fitness {executor_fitness}); keep the goal, transfer to {target}"

  - id: unobservable_failure_late
    when: { terminal: false, handoff_met: false, executor_finished: true, target_unseen: true, belief_done: ">= 0.5" }
    update: { promote: next }
    explain: "{executor} gave {active} up, perception has nothing on its target, and the stage belief says the stage is more likely done than not (p {belief_done}; 1 without a belief): advance rather than search again for what cannot be seen"

  - id: unsupported_handoff_refine
    when: { executor_stopped: true, handoff_met: false, can_refine: true }
    update: refine
    explain: "{executor} ended but the handoff of {active} is not grounded; sharpen the requirement ({target})"

  - id: unsupported_handoff_transfer
    when: { executor_stopped: true, handoff_met: false, alternative_carrier: true, already_transferred: false }
    update: transfer
    explain: "{executor} ended short of the handoff of {active}; hand the stage to {target}, which can finish it"

  - id: unsupported_handoff_block
    when: { executor_stopped: true, handoff_met: false }
    update: continue
    explain: "{executor} ended but the handoff of {active} is not grounded; keep the stage and do not advance"

  - id: vague_contract
    when: { expected_seen: true, grounding_uncertain: ">= 0.5", can_refine: true, executor_trust: "< trusted" }
    update: refine
    explain: "expected evidence is in view but ambiguous (uncertainty {grounding_uncertain}), and {executor} is not trusted enough (trust {executor_trust}) to carry the stage on its own judgement; sharpen the requirement ({target})"

  - id: otherwise_continue
    update: continue
    explain: "no misalignment detected; continue {active} with {executor}"
