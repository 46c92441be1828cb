-- The ladder's schema, version 1. Written once for SQLite and PostgreSQL: BIGINT, DOUBLE
-- PRECISION and TEXT only (flags are 0/1 BIGINTs), ids given by the ladder, times in Unix ms.
CREATE TABLE entrants (
    id BIGINT PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    kind TEXT NOT NULL,
    builtin TEXT,
    token_hash TEXT NOT NULL,
    active BIGINT NOT NULL,
    removed BIGINT NOT NULL,
    created_ms BIGINT NOT NULL,
    rating DOUBLE PRECISION NOT NULL,
    rd DOUBLE PRECISION NOT NULL,
    volatility DOUBLE PRECISION NOT NULL,
    games BIGINT NOT NULL,
    wins BIGINT NOT NULL,
    draws BIGINT NOT NULL,
    losses BIGINT NOT NULL,
    goals_for BIGINT NOT NULL,
    goals_against BIGINT NOT NULL,
    home_games BIGINT NOT NULL
);
CREATE TABLE matches (
    id BIGINT PRIMARY KEY,
    home BIGINT NOT NULL REFERENCES entrants (id),
    away BIGINT NOT NULL REFERENCES entrants (id),
    state TEXT NOT NULL,
    seed BIGINT NOT NULL,
    minutes DOUBLE PRECISION NOT NULL,
    created_ms BIGINT NOT NULL,
    started_ms BIGINT,
    finished_ms BIGINT,
    home_goals BIGINT,
    away_goals BIGINT,
    forfeit TEXT,
    replay TEXT,
    note TEXT,
    replaces BIGINT
);
CREATE INDEX matches_state ON matches (state);
CREATE INDEX matches_home ON matches (home);
CREATE INDEX matches_away ON matches (away);
CREATE TABLE rating_history (
    match_id BIGINT NOT NULL REFERENCES matches (id),
    entrant BIGINT NOT NULL REFERENCES entrants (id),
    finished_ms BIGINT NOT NULL,
    rating DOUBLE PRECISION NOT NULL,
    rd DOUBLE PRECISION NOT NULL,
    PRIMARY KEY (match_id, entrant)
);
