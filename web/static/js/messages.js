// @ts-check
// Types only: what the server sends the pages, as JSDoc typedefs for the type check
// (`make check-js`). No page loads this file: modules name these types with
// `import("./messages.js")` inside JSDoc, which the browser never evaluates.
//
// The live payloads are server/runtime/payloads.py's (field by field; a field marked
// STAFF there is absent on the participant's socket, so every field but a few is
// optional here). Events and staff progress carry a free-form `detail` merged into the
// top level: they keep an index signature of their own. The REST rows are those of
// server/api/_routes_*.py.

/**
 * One live frame ("state" topic, StateFrame); angles in degrees, SI otherwise.
 * @typedef {object} StateFrame
 * @property {number} t_s  session time [s]
 * @property {number} seq
 * @property {string} session_id
 * @property {string} phase
 * @property {number | null} [q_f_deg]
 * @property {number | null} [target_deg]
 * @property {number | null} [trial_index]  0-based
 * @property {number | null} [trials_in_block]
 * @property {number} [dwell_progress]  0..1
 * @property {boolean | null} [in_target]
 * @property {string | null} [instruction]
 * @property {number | null} [cue_deg]
 * @property {number | null} [cue_urd_deg]
 * @property {string | null} [cue_axis]  "fe" | "urd"
 * @property {number | null} [repetition]
 * @property {number | null} [repetitions]
 * @property {string | null} [questionnaire]
 * @property {boolean | null} [waiting_for_participant]
 * @property {boolean | null} [awaiting_task_shown]
 * @property {string | null} [task_phase]
 * @property {number | null} [q_r_deg]
 * @property {number | null} [k_nm_rad]
 * @property {number | null} [d_nm_s_rad]
 * @property {number | null} [tau_f_nm]
 * @property {number | null} [tau_ext_nm]
 * @property {number[]} [activations]
 * @property {(number | null)[]} [emg_rms]  per channel (null: not finite)
 * @property {number | null} [emg_t_s]  session time of the newest EMG sample [s]
 * @property {number | null} [arrival_t_s]  loop time of the read that delivered it [s]
 * @property {string | null} [source_state]
 * @property {boolean} [source_stalled]
 * @property {boolean} [target_visible]
 * @property {boolean} [paused]
 * @property {number | null} [block_index]  0-based
 * @property {number | null} [n_trials]
 * @property {string | null} [cocontraction]
 */

/**
 * The task page's geometry (ScreenInfo).
 * @typedef {object} ScreenInfo
 * @property {number} px_per_deg
 * @property {number} px_per_dp
 * @property {number} cursor_radius_dp
 * @property {number} target_radius_dp
 * @property {number} axis_limit_deg
 * @property {number[]} [targets_deg]
 * @property {number | null} [start_deg]
 */

/**
 * The questionnaire the session waits for (QuestionnaireDue).
 * @typedef {object} QuestionnaireDue
 * @property {string} id
 * @property {number | null} [block_index]
 * @property {number | null} [occasion]
 * @property {number | null} [after_trial]
 * @property {boolean | null} [mid_block]
 */

/**
 * The running activity (ActivityInfo).
 * @typedef {object} ActivityInfo
 * @property {string} phase
 * @property {boolean} [paused]
 * @property {string | null} [questionnaire]
 * @property {number | null} [block_index]
 * @property {number | null} [occasion]
 * @property {number | null} [after_trial]
 * @property {boolean | null} [mid_block]
 * @property {boolean | null} [awaiting_task_shown]
 * @property {number | null} [step_index]
 * @property {string | null} [block_name]
 * @property {string | null} [normalizer_source]
 */

/** @typedef {{kind: "signal_check", index: number, source: string, duration_s: number}} SignalCheckStep */
/** @typedef {{kind: "calibration", index: number, contractions: string[], contraction_s: number,
 *             rest_s: number}} CalibrationStep */
/** @typedef {{kind: "acquisition", index: number, fe_repetitions: number,
 *             urd_repetitions: number}} AcquisitionStep */
/** @typedef {{kind: "training", index: number, method: string}} TrainingStep */
/** Trials first_trial .. first_trial + target_indices.length - 1 of a block (0-based).
 * @typedef {{kind: "trials", index: number, block_index: number, block_name: string,
 *            block_kind: string, method: string, first_trial: number,
 *            target_indices: number[], block_trials: number, force_field: boolean,
 *            first_of_block: boolean}} TrialsStep */
/** @typedef {{kind: "questionnaire", index: number, block_index: number, block_name: string,
 *             method: string, ref: string, after_trial: number}} QuestionnaireStep */

/**
 * One step of the protocol plan (server/task/_plan.py, `to_record`); `index` is its
 * position in the plan.
 * @typedef {SignalCheckStep | CalibrationStep | AcquisitionStep | TrainingStep | TrialsStep
 *   | QuestionnaireStep} PlanStep
 */

/**
 * One command the server offers now (server/runtime/_allowed.py): enabled exactly when
 * `allowed`; `warning` asks for the clinician's confirmation.
 * @typedef {{command: string, args?: Record<string, unknown>, allowed: boolean,
 *            reason?: string | null, warning?: string | null}} AllowedCommand
 */

/**
 * The "session" topic (SessionInfo, SessionRunner.describe).
 * @typedef {object} SessionInfo
 * @property {string | null} [session_id]
 * @property {number | null} [t_s]
 * @property {string} phase  "idle" when no session is open
 * @property {ActivityInfo | null} [activity]
 * @property {number | null} [step_index]
 * @property {string | null} [step_kind]
 * @property {string | null} [block_kind]
 * @property {string | null} [instructions]
 * @property {boolean} [awaiting_ready]
 * @property {boolean | null} [awaiting_task_shown]
 * @property {boolean} [paused]
 * @property {QuestionnaireDue | null} [questionnaire]
 * @property {number | null} [n_trials]
 * @property {number | null} [trial_index]
 * @property {ScreenInfo | null} [screen]
 * @property {string | null} [message]
 * @property {PlanStep | null} [next_step]
 * @property {number | null} [block_index]
 * @property {PlanStep[]} [plan]
 * @property {number[]} [steps_done]
 * @property {AllowedCommand[] | null} [allowed_commands]  null: not part of this message
 */

/**
 * The snapshot on every (re)connect (Snapshot): a SessionInfo and the rest of the state;
 * `progress` is the last progress message, `progress_by_kind` each kind's latest.
 * @typedef {SessionInfo & {
 *   open?: boolean,
 *   state?: StateFrame | null,
 *   session?: {participant_code?: string, protocol?: string, source?: string | null,
 *              calibrated?: boolean, [k: string]: unknown} | null,
 *   progress?: Progress | null,
 *   progress_by_kind?: Record<string, Progress>,
 *   recent_events?: LiveEvent[],
 *   faults?: Record<string, number>,
 *   results?: Record<string, Record<string, any>>,
 *   health?: import("./dash_health.js").Health | null,
 * }} Snapshot
 */

/**
 * A "progress" message: `kind` names the step, the rest is that step's (calibration
 * and acquisition are typed on the server, the others carry a free-form detail).
 * @typedef {{kind: string, [k: string]: any}} Progress
 */

/**
 * An "events" message: `kind` and the session time, the rest is the event's detail.
 * @typedef {{kind: string, t_s?: number, [k: string]: any}} LiveEvent
 */

/**
 * The answer to a command (`{type: "result"}` over the socket, or POST /api/commands).
 * @typedef {{ok: boolean, message?: string | null, code?: string, data?: any}} CommandResult
 */

// ----- REST rows (dashboard)

/** GET /api/sessions (SessionSummary).
 * @typedef {{session_id: string, participant_code: string, created_utc: string,
 *            open?: boolean, phase?: string | null}} SessionRow */

/** GET /api/participants. @typedef {{code: string, sessions: string[]}} ParticipantRow */

/** GET /api/links (Link.public plus its url).
 * @typedef {{id: number, token: string, role: string, session_id: string | null,
 *            label: string, created_utc: string, created_by: string,
 *            confirmed_utc: string | null, revoked_utc: string | null, active: boolean,
 *            url: string}} LinkRow */

/** GET /api/sessions/{id}/exports. @typedef {{name: string, bytes: number, url: string}} ExportRow */

/** GET /api/sessions/{id}/trials (a stored trial) or a live trial_end event.
 * @typedef {{block_index?: number | null, trial_index?: number | null, outcome?: string,
 *            start_t_s?: number | null, end_t_s?: number | null, t_s?: number,
 *            elapsed_s?: number | null, near_misses?: number | null,
 *            target_deg?: number | null, target_rad?: number | null,
 *            measures?: Record<string, any> | null, [k: string]: any}} TrialRow */

export {};
