//! Derivative-free policy search: every method balances the cart-pole with a linear policy
//! within the stated budget, deterministically whatever the thread count; bad settings are
//! typed errors.

use crate::common::with_threads;
use rfx_core::{Error, System};
use rfx_rl::robust::{PolicyKind, SearchConfig, SearchMethod, episode_return, search, search_from};
use rfx_sim::{CartPole, CartPoleBalance, CartPoleConfig};

fn cartpole() -> rfx_core::Result<Box<dyn System>> {
    Ok(Box::new(CartPole::new(CartPoleConfig::balance()).map_err(
        |e| rfx_core::Error::System {
            system: "cartpole".into(),
            source: Box::new(e),
        },
    )?))
}

/// The budget: 30 iterations of 16 candidates (ARS: 16 directions at ±), 2 episodes of 200
/// steps each, at most 30 × 33 × 2 + 2 (the start) = 1982 rollouts.
fn config(method: SearchMethod) -> SearchConfig {
    SearchConfig {
        method,
        iterations: 30,
        population: 16,
        elites: 4,
        episodes: 2,
        steps: 200,
        seed: 1,
        ..Default::default()
    }
}

#[test]
fn every_method_balances_the_cartpole_with_a_linear_policy() {
    let task = CartPoleBalance::default();
    for method in [SearchMethod::Ars, SearchMethod::Cem, SearchMethod::Ga] {
        let found = search(&cartpole, &task, PolicyKind::Linear, &config(method)).unwrap();
        assert!(
            found.rollouts <= 1982,
            "{method}: {} rollouts",
            found.rollouts
        );
        // Judged on start states the search never saw.
        let fresh: Vec<f64> = (1000..1010)
            .map(|s| episode_return(&cartpole, &task, PolicyKind::Linear, &found.params, 200, s))
            .collect::<Result<_, _>>()
            .unwrap();
        let mean = fresh.iter().sum::<f64>() / fresh.len() as f64;
        eprintln!(
            "{method}: {} rollouts, fresh-start mean return {mean:.1}",
            found.rollouts
        );
        assert!(mean >= 190.0, "{method} reached only {mean} ({fresh:?})");
        assert!(found.history.windows(2).all(|w| w[1] >= w[0]));
    }
}

#[test]
fn a_warm_start_is_kept_when_no_candidate_beats_it() {
    // The optimum of -(x - 3)² as the start, and candidates drawn far from it.
    let episode = |p: &[f64], _seed: u64| Ok(-(p[0] - 3.0).powi(2));
    for method in [SearchMethod::Ars, SearchMethod::Cem, SearchMethod::Ga] {
        let c = SearchConfig {
            method,
            iterations: 2,
            population: 8,
            elites: 2,
            noise_std: 5.0,
            ..Default::default()
        };
        let found = search_from(vec![3.0], &episode, &c).unwrap();
        assert_eq!(found.params, vec![3.0], "{method}");
        assert_eq!(found.score, 0.0, "{method}");
    }
}

#[test]
fn the_result_does_not_depend_on_the_thread_count() {
    let task = CartPoleBalance::default();
    let run = |threads: usize| {
        with_threads(threads, || {
            let c = SearchConfig {
                iterations: 4,
                alpha_r: 0.5,
                alpha_pi: 0.5,
                ..config(SearchMethod::Cem)
            };
            search(&cartpole, &task, PolicyKind::Mlp { hidden: 4 }, &c).unwrap()
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn the_robust_objective_charges_spread() {
    let task = CartPoleBalance::default();
    let plain = search(
        &cartpole,
        &task,
        PolicyKind::Linear,
        &SearchConfig {
            iterations: 3,
            ..config(SearchMethod::Cem)
        },
    )
    .unwrap();
    assert_eq!(plain.score, plain.mean_return);
    let robust = search(
        &cartpole,
        &task,
        PolicyKind::Linear,
        &SearchConfig {
            iterations: 3,
            alpha_r: 1.0,
            alpha_pi: 1.0,
            ..config(SearchMethod::Cem)
        },
    )
    .unwrap();
    assert!(robust.score <= robust.mean_return);
}

#[test]
fn bad_settings_are_typed_errors() {
    let task = CartPoleBalance::default();
    let bad = |c: SearchConfig| search(&cartpole, &task, PolicyKind::Linear, &c).unwrap_err();
    assert!(matches!(
        bad(SearchConfig {
            elites: 20,
            population: 10,
            ..Default::default()
        }),
        Error::InvalidOption { .. }
    ));
    assert!(matches!(
        bad(SearchConfig {
            noise_std: -1.0,
            ..Default::default()
        }),
        Error::InvalidOption { .. }
    ));
    assert!(matches!(
        bad(SearchConfig {
            alpha_pi: 1.0,
            perturbations: 1,
            ..Default::default()
        }),
        Error::InvalidOption { .. }
    ));
    assert!(matches!(
        search(
            &cartpole,
            &task,
            PolicyKind::Mlp { hidden: 0 },
            &SearchConfig::default()
        ),
        Err(Error::InvalidOption { .. })
    ));
    let unknown: Result<SearchMethod, _> = "hill-climb".parse();
    assert!(matches!(unknown, Err(Error::UnknownName { .. })));
    assert_eq!("CEM".parse::<SearchMethod>().unwrap(), SearchMethod::Cem);
}

#[test]
fn search_methods_have_one_name_each_in_every_form() {
    let names = ["ars", "cem", "ga"];
    assert_eq!(SearchMethod::NAMES, names);
    for (&method, name) in SearchMethod::ALL.iter().zip(names) {
        assert_eq!(
            serde_json::to_string(&method).unwrap(),
            format!("\"{name}\"")
        );
        assert_eq!(
            serde_json::from_str::<SearchMethod>(&format!("\"{name}\"")).unwrap(),
            method
        );
        assert_eq!(method.to_string(), name);
        assert_eq!(
            name.to_ascii_uppercase().parse::<SearchMethod>().unwrap(),
            method
        );
    }
    // Spellings accepted before the names had one list.
    assert_eq!("genetic".parse::<SearchMethod>().unwrap(), SearchMethod::Ga);
    assert_eq!(
        "random-search".parse::<SearchMethod>().unwrap(),
        SearchMethod::Ars
    );
    match "no-such-name".parse::<SearchMethod>() {
        Err(Error::UnknownName { kind, valid, .. }) => {
            assert_eq!(kind, "search method");
            assert_eq!(valid, names);
        }
        other => panic!("{other:?}"),
    }
}
