//! The storage layer on SQLite (always) and on PostgreSQL (when LADDER_TEST_POSTGRES names a
//! server's URL: scripts/test_ladder_postgres.sh installs and starts one): migrations, atomic
//! results that count once, restart recovery, the same answers on both.

use ladder::glicko;
use ladder::store::{Outcome, Store, StoreError};

fn outcome(h: u32, a: u32) -> Outcome {
    Outcome {
        home_goals: h,
        away_goals: a,
        forfeit: None,
        replay: None,
        note: None,
    }
}

/// The stores to test: a fresh SQLite file, and PostgreSQL when configured.
async fn stores(name: &str) -> Vec<Store> {
    let dir = std::env::temp_dir().join(format!("ladder-store-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut v = vec![Store::open(&format!(
        "sqlite://{}?mode=rwc",
        dir.join("db.sqlite").display()
    ))
    .await
    .unwrap()];
    if let Ok(url) = std::env::var("LADDER_TEST_POSTGRES") {
        let s = Store::open(&url).await.unwrap();
        // a clean schema a test
        for t in ["rating_history", "matches", "entrants", "schema_version"] {
            sqlx::query(&format!("DROP TABLE IF EXISTS {t} CASCADE"))
                .execute(s.pool())
                .await
                .unwrap();
        }
        drop(s);
        v.push(Store::open(&url).await.unwrap());
    }
    v
}

#[tokio::test]
async fn a_result_counts_once_and_rates_both_sides_in_one_transaction() {
    for s in stores("once").await {
        assert_eq!(s.schema_version().await.unwrap(), 1, "{}", s.url);
        let a = s
            .add_entrant("a", "builtin", Some("scripted"), "h1", true)
            .await
            .unwrap();
        let b = s
            .add_entrant("b", "policy", None, "h2", true)
            .await
            .unwrap();
        assert!(matches!(
            s.add_entrant("a", "live", None, "h3", true).await,
            Err(StoreError::NameTaken(_))
        ));
        let m = s.queue(a.id, b.id, 7, 10.0, None).await.unwrap();
        assert!(s.start(m).await.unwrap());
        assert!(
            !s.start(m).await.unwrap(),
            "a running match is not started again"
        );
        let done = s.finish(m, &outcome(3, 1)).await.unwrap();
        assert_eq!(done.home_score(), Some(1.0));
        // a second finish of the same match is refused and changes nothing
        let again = s.finish(m, &outcome(0, 5)).await;
        assert!(
            matches!(again, Err(StoreError::NotRunning { .. })),
            "{again:?}"
        );
        let (a2, b2) = (
            s.entrant(a.id).await.unwrap(),
            s.entrant(b.id).await.unwrap(),
        );
        let (ra, rb) = glicko::after_game(&glicko::START, &glicko::START, 1.0);
        assert!((a2.rating - ra.rating).abs() < 1e-9 && (b2.rating - rb.rating).abs() < 1e-9);
        assert_eq!(
            (
                a2.games,
                a2.wins,
                a2.goals_for,
                a2.goals_against,
                a2.home_games
            ),
            (1, 1, 3, 1, 1)
        );
        assert_eq!(
            (
                b2.games,
                b2.losses,
                b2.goals_for,
                b2.goals_against,
                b2.home_games
            ),
            (1, 1, 1, 3, 0)
        );
        assert_eq!(s.history(a.id).await.unwrap().len(), 1);
        assert_eq!(s.meetings().await.unwrap().get(&(a.id, b.id)), Some(&1));
    }
}

#[tokio::test]
async fn a_restart_voids_the_running_match_and_queues_it_again() {
    for s in stores("restart").await {
        let a = s
            .add_entrant("a", "builtin", Some("scripted"), "h1", true)
            .await
            .unwrap();
        let b = s
            .add_entrant("b", "builtin", Some("random"), "h2", true)
            .await
            .unwrap();
        let m1 = s.queue(a.id, b.id, 1, 10.0, None).await.unwrap();
        s.start(m1).await.unwrap();
        s.finish(m1, &outcome(2, 2)).await.unwrap();
        let m2 = s.queue(b.id, a.id, 2, 10.0, None).await.unwrap();
        s.start(m2).await.unwrap();
        let void = s.void_unfinished().await.unwrap();
        assert_eq!(void.iter().map(|m| m.id).collect::<Vec<_>>(), vec![m2]);
        assert_eq!(s.get_match(m2).await.unwrap().state, "void");
        let q = s.next_queued().await.unwrap().unwrap();
        assert_eq!(
            (q.home, q.away, q.seed, q.replaces),
            (b.id, a.id, 2, Some(m2))
        );
        assert!(matches!(
            s.finish(m2, &outcome(1, 0)).await,
            Err(StoreError::NotRunning { .. })
        ));
        assert_eq!(
            s.entrant(a.id).await.unwrap().games,
            1,
            "the void match rated nobody"
        );
        // a forfeit: the forfeiting side loses, no goals counted
        s.start(q.id).await.unwrap();
        let f = Outcome {
            forfeit: Some("home"),
            ..outcome(0, 0)
        };
        s.finish(q.id, &f).await.unwrap();
        let (a2, b2) = (
            s.entrant(a.id).await.unwrap(),
            s.entrant(b.id).await.unwrap(),
        );
        assert_eq!((a2.wins, a2.draws, b2.losses, b2.draws), (1, 1, 1, 1));
        assert_eq!((a2.goals_for, b2.goals_for), (2, 2));
    }
}
