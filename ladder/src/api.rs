//! The HTTP API (JSON) and the web pages, one router. Every refusal is a status with
//! `{"error": "..."}`: 400 bad input, 401/403 tokens, 404 unknown ids, 409 a taken name, 413 an
//! upload over the limit, 422 an upload that is not a valid policy, 429 too many requests,
//! 507 a full ladder.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use axum::extract::{ConnectInfo, DefaultBodyLimit, Path, Query, Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, put};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};

use crate::store::{Entrant, Match, StoreError};
use crate::views::{self, Detail, Standing};
use crate::{hash_token, new_token, page, Ladder};

#[derive(Debug)]
pub struct ApiError(pub StatusCode, pub String);

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(serde_json::json!({ "error": self.1 }))).into_response()
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        let code = match e {
            StoreError::NoEntrant(_) | StoreError::NoMatch(_) => StatusCode::NOT_FOUND,
            StoreError::NameTaken(_) => StatusCode::CONFLICT,
            StoreError::Busy(_) => StatusCode::SERVICE_UNAVAILABLE,
            _ => StatusCode::INTERNAL_SERVER_ERROR,
        };
        ApiError(code, e.to_string())
    }
}

type ApiResult<T> = Result<T, ApiError>;

fn bad(code: StatusCode, msg: impl Into<String>) -> ApiError {
    ApiError(code, msg.into())
}

fn too_large(limit: usize) -> ApiError {
    bad(
        StatusCode::PAYLOAD_TOO_LARGE,
        format!("the upload is larger than {limit} bytes (--max-upload-mib)"),
    )
}

/// The ladder's router.
pub fn router(ladder: Arc<Ladder>) -> Router {
    Router::new()
        .route("/", get(leaderboard_page))
        .route("/entrants/{id}", get(entrant_page))
        .route("/matches/{id}/replay.html", get(replay_page))
        .route("/api/status", get(status))
        .route("/api/standings", get(standings))
        .route("/api/entrants", get(list_entrants).post(register))
        .route("/api/entrants/{id}", get(entrant_detail).delete(remove))
        .route("/api/entrants/{id}/token", axum::routing::post(rotate))
        // the upload's body is read by the handler, after its token is checked, up to
        // the limit (its own 413 in JSON)
        .route(
            "/api/entrants/{id}/policy",
            put(upload).layer(DefaultBodyLimit::disable()),
        )
        .route("/api/matches", get(list_matches))
        .route("/api/matches/{id}", get(match_detail))
        .route("/api/matches/{id}/replay", get(replay_file))
        .route("/api/live/seat", get(seat))
        .layer(middleware::from_fn_with_state(ladder.clone(), rate_limit))
        .with_state(ladder)
}

async fn rate_limit(
    State(l): State<Arc<Ladder>>,
    ConnectInfo(addr): ConnectInfo<SocketAddr>,
    req: Request,
    next: Next,
) -> Response {
    if !l.allow(addr.ip()) {
        return bad(
            StatusCode::TOO_MANY_REQUESTS,
            format!(
                "more than {} requests a minute from {}",
                l.cfg.requests_per_minute,
                addr.ip()
            ),
        )
        .into_response();
    }
    next.run(req).await
}

fn bearer(h: &HeaderMap) -> ApiResult<String> {
    h.get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::to_string)
        .ok_or_else(|| {
            bad(
                StatusCode::UNAUTHORIZED,
                "send `Authorization: Bearer <token>`",
            )
        })
}

/// The entrant `id` when the request carries its token.
async fn owner(l: &Ladder, h: &HeaderMap, id: i64) -> ApiResult<Entrant> {
    let token = bearer(h)?;
    let e = l.store.entrant(id).await?;
    match l.store.entrant_by_token(&hash_token(&token)).await? {
        Some(me) if me.id == e.id => Ok(e),
        _ => Err(bad(
            StatusCode::FORBIDDEN,
            format!("the token is not entrant {id}'s"),
        )),
    }
}

#[derive(Debug, Serialize)]
struct Status {
    /// The stopping condition holds (`--until-met`, `--max-matches`): no more matches.
    stopped: bool,
    matches_done: usize,
    entrants: usize,
    minutes: f32,
    /// The scheduler: running, restarts after errors, the last error.
    scheduler: crate::SchedulerState,
}

async fn status(State(l): State<Arc<Ladder>>) -> ApiResult<Json<Status>> {
    let stopped = *l.done.borrow();
    Ok(Json(Status {
        stopped,
        matches_done: l.store.finished().await?.len(),
        entrants: l
            .store
            .entrants()
            .await?
            .iter()
            .filter(|e| !e.removed)
            .count(),
        minutes: l.cfg.minutes,
        scheduler: crate::lock(&l.scheduler).clone(),
    }))
}

async fn standings(State(l): State<Arc<Ladder>>) -> ApiResult<Json<Vec<Standing>>> {
    Ok(Json(views::standings(&l.store).await?))
}

async fn list_entrants(State(l): State<Arc<Ladder>>) -> ApiResult<Json<Vec<Entrant>>> {
    Ok(Json(l.store.entrants().await?))
}

#[derive(Debug, Deserialize)]
struct Register {
    name: String,
    kind: String,
}

#[derive(Debug, Serialize)]
struct Registered {
    id: i64,
    name: String,
    kind: String,
    /// The entrant's secret: uploads and live seats need it. Shown once.
    token: String,
}

fn valid_name(n: &str) -> bool {
    (1..=40).contains(&n.len())
        && n.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
}

async fn register(
    State(l): State<Arc<Ladder>>,
    body: Bytes,
) -> ApiResult<(StatusCode, Json<Registered>)> {
    let r: Register = serde_json::from_slice(&body).map_err(|e| {
        bad(
            StatusCode::BAD_REQUEST,
            format!(
                "the body must be JSON {{\"name\": ..., \"kind\": \"policy\" | \"live\"}}: {e}"
            ),
        )
    })?;
    if !valid_name(&r.name) {
        return Err(bad(
            StatusCode::BAD_REQUEST,
            format!(
                "name {:?}: 1 to 40 letters, digits, '-', '_' or '.'",
                r.name
            ),
        ));
    }
    if r.kind != "policy" && r.kind != "live" {
        return Err(bad(
            StatusCode::BAD_REQUEST,
            format!("kind {:?}: \"policy\" (then upload it) or \"live\"", r.kind),
        ));
    }
    let count = l
        .store
        .entrants()
        .await?
        .iter()
        .filter(|e| !e.removed)
        .count();
    if count >= l.cfg.max_entrants {
        return Err(bad(
            StatusCode::INSUFFICIENT_STORAGE,
            format!("the ladder is full ({} entrants)", l.cfg.max_entrants),
        ));
    }
    let token = new_token();
    // a policy plays once uploaded; a live agent whenever it waits for a seat
    let e = l
        .store
        .add_entrant(
            &r.name,
            &r.kind,
            None,
            &hash_token(&token),
            r.kind == "live",
        )
        .await?;
    tracing::info!(id = e.id, name = %e.name, kind = %e.kind, "registered");
    Ok((
        StatusCode::CREATED,
        Json(Registered {
            id: e.id,
            name: e.name,
            kind: e.kind,
            token,
        }),
    ))
}

async fn upload(
    State(l): State<Arc<Ladder>>,
    Path(id): Path<i64>,
    headers: HeaderMap,
    body: axum::body::Body,
) -> ApiResult<Json<Entrant>> {
    // the token first: nothing of the body is read for a request that may not upload
    let e = owner(&l, &headers, id).await?;
    if e.kind != "policy" {
        return Err(bad(
            StatusCode::BAD_REQUEST,
            format!(
                "entrant {id} is a {} entrant: only policy entrants upload",
                e.kind
            ),
        ));
    }
    if let Err(wait) = l.upload_allowed(id) {
        return Err(bad(
            StatusCode::TOO_MANY_REQUESTS,
            format!(
                "entrant {id} uploaded a policy less than {} s ago: wait {} s",
                l.cfg.upload_every.as_secs(),
                wait.as_secs() + 1
            ),
        ));
    }
    let limit = l.cfg.max_upload_bytes;
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large(limit));
    }
    // a slot among the validations running now, or 503 at once (no queue to fill)
    let Ok(_slot) = l.validations.clone().try_acquire_owned() else {
        return Err(bad(
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "{} uploads are being validated now, the limit: try again in a few seconds",
                l.cfg.max_validations
            ),
        ));
    };
    let body = axum::body::to_bytes(body, limit)
        .await
        .map_err(|_| too_large(limit))?;
    let root = l.policy_root(id);
    let version = Ladder::new_version();
    let scratch = l.scratch_dir().join(format!("{id}-{version}"));
    let world = l.cfg.world.clone();
    let v = version.clone();
    tokio::task::spawn_blocking(move || crate::upload::accept(&body, &scratch, &root, &v, &world))
        .await
        .map_err(|e| bad(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
        .map_err(|r| {
            bad(
                StatusCode::UNPROCESSABLE_ENTITY,
                format!("upload refused: {r}"),
            )
        })?;
    l.uploaded(id);
    l.store.set_active(id, true).await?;
    tracing::info!(id, version, "policy uploaded and accepted");
    Ok(Json(l.store.entrant(id).await?))
}

#[derive(Debug, Serialize)]
struct Rotated {
    id: i64,
    /// The entrant's new token (the old one no longer works). Shown once.
    token: String,
}

/// A new token for the entrant whose token the request carries.
async fn rotate(
    State(l): State<Arc<Ladder>>,
    Path(id): Path<i64>,
    headers: HeaderMap,
) -> ApiResult<Json<Rotated>> {
    let e = owner(&l, &headers, id).await?;
    let token = new_token();
    l.store.set_token_hash(e.id, &hash_token(&token)).await?;
    tracing::info!(id, "token rotated");
    Ok(Json(Rotated { id, token }))
}

async fn remove(
    State(l): State<Arc<Ladder>>,
    Path(id): Path<i64>,
    headers: HeaderMap,
) -> ApiResult<StatusCode> {
    let token = bearer(&headers)?;
    if hash_token(&token) != l.cfg.admin_hash {
        return Err(bad(
            StatusCode::FORBIDDEN,
            "removing an entrant needs the admin token",
        ));
    }
    l.store.remove(id).await?;
    Ok(StatusCode::NO_CONTENT)
}

/// An entrant's detail, with its back-off from the running ladder.
async fn detail_of(l: &Ladder, id: i64) -> ApiResult<Detail> {
    let mut d = views::detail(&l.store, id).await?;
    d.backoff = l.backoff(id).map(|b| views::BackOffView {
        strikes: b.strikes,
        until_ms: b.until_ms,
    });
    Ok(d)
}

async fn entrant_detail(
    State(l): State<Arc<Ladder>>,
    Path(id): Path<i64>,
) -> ApiResult<Json<Detail>> {
    Ok(Json(detail_of(&l, id).await?))
}

#[derive(Debug, Deserialize)]
struct MatchQuery {
    entrant: Option<i64>,
    limit: Option<i64>,
}

async fn list_matches(
    State(l): State<Arc<Ladder>>,
    Query(q): Query<MatchQuery>,
) -> ApiResult<Json<Vec<Match>>> {
    let limit = q.limit.unwrap_or(100).clamp(1, 10_000);
    Ok(Json(l.store.matches(q.entrant, limit).await?))
}

async fn match_detail(State(l): State<Arc<Ladder>>, Path(id): Path<i64>) -> ApiResult<Json<Match>> {
    Ok(Json(l.store.get_match(id).await?))
}

async fn replay_bytes(l: &Ladder, id: i64) -> ApiResult<Vec<u8>> {
    let m = l.store.get_match(id).await?;
    let Some(name) = m.replay else {
        return Err(bad(
            StatusCode::NOT_FOUND,
            format!(
                "match {id} has no replay ({})",
                m.note.unwrap_or_else(|| m.state.clone())
            ),
        ));
    };
    tokio::fs::read(l.replays_dir().join(&name))
        .await
        .map_err(|e| {
            bad(
                StatusCode::NOT_FOUND,
                format!("match {id}'s replay {name}: {e}"),
            )
        })
}

async fn replay_file(State(l): State<Arc<Ladder>>, Path(id): Path<i64>) -> ApiResult<Response> {
    let bytes = replay_bytes(&l, id).await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

#[derive(Debug, Deserialize)]
struct SeatQuery {
    wait: Option<u64>,
}

async fn seat(
    State(l): State<Arc<Ladder>>,
    headers: HeaderMap,
    Query(q): Query<SeatQuery>,
) -> ApiResult<Response> {
    let token = bearer(&headers)?;
    let Some(me) = l.store.entrant_by_token(&hash_token(&token)).await? else {
        return Err(bad(StatusCode::FORBIDDEN, "no entrant has this token"));
    };
    if me.kind != "live" {
        return Err(bad(
            StatusCode::BAD_REQUEST,
            format!("entrant {} is a {} entrant, not live", me.id, me.kind),
        ));
    }
    let wait = Duration::from_secs(q.wait.unwrap_or(25).min(60));
    Ok(match l.live.poll(me.id, wait).await {
        Some(s) => Json(s).into_response(),
        None => StatusCode::NO_CONTENT.into_response(),
    })
}

async fn leaderboard_page(State(l): State<Arc<Ladder>>) -> ApiResult<Html<String>> {
    let s = views::standings(&l.store).await?;
    let recent = l.store.matches(None, 30).await?;
    let names: BTreeMap<i64, String> = s
        .iter()
        .map(|x| (x.entrant.id, x.entrant.name.clone()))
        .collect();
    Ok(Html(page::leaderboard(&s, &recent, &names)))
}

async fn entrant_page(
    State(l): State<Arc<Ladder>>,
    Path(id): Path<i64>,
) -> ApiResult<Html<String>> {
    let d = detail_of(&l, id).await?;
    let names: BTreeMap<i64, String> = l
        .store
        .entrants()
        .await?
        .into_iter()
        .map(|e| (e.id, e.name))
        .collect();
    let ms = l.store.matches(Some(id), 50).await?;
    Ok(Html(page::entrant(&d, &ms, &names)))
}

async fn replay_page(State(l): State<Arc<Ladder>>, Path(id): Path<i64>) -> ApiResult<Html<String>> {
    let bytes = replay_bytes(&l, id).await?;
    let replay = eval::replay::Replay::from_bytes(&bytes).map_err(|e| {
        bad(
            StatusCode::INTERNAL_SERVER_ERROR,
            format!("match {id}'s replay: {e}"),
        )
    })?;
    let html = replay
        .html(0)
        .map_err(|e| bad(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
    Ok(Html(html))
}
