//! Direct manipulation (Sec. 4.4, 6 and Figure 6 of the paper): the model
//! behind `spacetime serve`, usable without any HTTP server.
//!
//! An [`EditorClip`] is a clip opened once (height, foot contacts, original
//! joint positions). A [`Session`] edits it: pins hold joints at world
//! positions and/or orientations over frame ranges, planted feet are held
//! where they are, and every edit refits the motion with the
//! [`IncrementalFitter`](crate::IncrementalFitter), so only the frames
//! whose constraints changed are solved again. Sessions keep an undo and
//! redo history of pins and options.
//!
//! [`Editor`] answers the JSON API (documented in `docs/editor-api.md`) for
//! many sessions at once, within a memory budget (each session's cost
//! estimated by [`EditorClip::session_bytes`] before it is built);
//! [`decode`] turns an HTTP request into a [`Request`] without touching
//! any state.

mod api;
mod session;

pub use api::{
    ABANDONED_AFTER, ApiError, DEFAULT_MEMORY_BUDGET, Editor, JointRef, MAX_BODY_BYTES,
    MAX_SESSIONS, OptionsBody, PinBody, Request, Response, decode, show_bytes,
};
pub use session::{
    EditorClip, EditorOptions, FitSummary, MAX_HISTORY, MAX_PINS, Pin, PinResidual, PinSpec,
    Session,
};
