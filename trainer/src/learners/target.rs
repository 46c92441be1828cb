//! The one target-network rule every learner follows: a hard copy every `every` updates, or
//! Polyak averaging with rate `tau` after each update.

use candle_nn::VarMap;

use crate::config::TargetUpdate;
use crate::nets::mixer::sorted_vars;

/// Moves a flat target parameter vector toward the online one after update number `updates`.
pub fn follow_vec(target: &mut [f32], online: &[f32], rule: TargetUpdate, updates: u64) {
    match rule {
        TargetUpdate::Hard { every } => {
            if updates.is_multiple_of(every.max(1)) {
                target.copy_from_slice(online);
            }
        }
        TargetUpdate::Soft { tau } => {
            for (t, o) in target.iter_mut().zip(online) {
                *t += tau * (o - *t);
            }
        }
    }
}

/// The same for a candle variable map (mixers, critics).
pub fn follow_map(
    target: &VarMap,
    online: &VarMap,
    rule: TargetUpdate,
    updates: u64,
) -> candle_core::Result<()> {
    let pairs = sorted_vars(online).into_iter().zip(sorted_vars(target));
    match rule {
        TargetUpdate::Hard { every } => {
            if updates.is_multiple_of(every.max(1)) {
                for ((_, o), (_, t)) in pairs {
                    t.set(o.as_tensor())?;
                }
            }
        }
        TargetUpdate::Soft { tau } => {
            for ((_, o), (_, t)) in pairs {
                let blended =
                    ((o.as_tensor() * tau as f64)? + (t.as_tensor() * (1.0 - tau as f64))?)?;
                t.set(&blended)?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hard_copies_on_schedule_and_soft_blends() {
        let mut t = vec![0.0f32; 2];
        follow_vec(&mut t, &[1.0, 2.0], TargetUpdate::Hard { every: 3 }, 2);
        assert_eq!(t, vec![0.0, 0.0]);
        follow_vec(&mut t, &[1.0, 2.0], TargetUpdate::Hard { every: 3 }, 3);
        assert_eq!(t, vec![1.0, 2.0]);
        follow_vec(&mut t, &[3.0, 2.0], TargetUpdate::Soft { tau: 0.5 }, 4);
        assert_eq!(t, vec![2.0, 2.0]);
    }
}
