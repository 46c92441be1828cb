//! The GRU cell of the agent networks, one row at a time, forward and backward.

use crate::nets::linalg::{sigmoid, tanh};

/// One GRU step for one row (PyTorch's equations): gates r, z from the input and hidden
/// projections, n = tanh(gi_n + r ⊙ gh_n), h' = (1 − z) ⊙ n + z ⊙ h.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn gru_cell(
    gi: &[f32],
    gh: &[f32],
    bi: &[f32],
    bh: &[f32],
    h: &[f32],
    gates: &mut [f32],
    ghn: &mut [f32],
    hnext: &mut [f32],
) {
    let hr = h.len();
    let (gi_r, rest) = gi.split_at(hr);
    let (gi_z, gi_n) = rest.split_at(hr);
    let (gh_r, rest) = gh.split_at(hr);
    let (gh_z, gh_n) = rest.split_at(hr);
    let (bi_r, rest) = bi.split_at(hr);
    let (bi_z, bi_n) = rest.split_at(hr);
    let (bh_r, rest) = bh.split_at(hr);
    let (bh_z, bh_n) = rest.split_at(hr);
    let (r, rest) = gates.split_at_mut(hr);
    let (z, nn) = rest.split_at_mut(hr);
    // every slice exactly hr long, so that no bounds check keeps the loops from vectorising
    let (gi_n, gh_n, bi_n, bh_n) = (&gi_n[..hr], &gh_n[..hr], &bi_n[..hr], &bh_n[..hr]);
    let (nn, ghn, hnext) = (&mut nn[..hr], &mut ghn[..hr], &mut hnext[..hr]);
    for k in 0..hr {
        r[k] = sigmoid((gi_r[k] + bi_r[k]) + (gh_r[k] + bh_r[k]));
        z[k] = sigmoid((gi_z[k] + bi_z[k]) + (gh_z[k] + bh_z[k]));
        ghn[k] = gh_n[k] + bh_n[k];
    }
    for k in 0..hr {
        nn[k] = tanh((gi_n[k] + bi_n[k]) + r[k] * ghn[k]);
        hnext[k] = (1.0 - z[k]) * nn[k] + z[k] * h[k];
    }
}

/// Backward of `gru_cell`: `dh` holds dL/dh' on entry and dL/dh (direct path z ⊙ dh') on exit;
/// writes the gradients of the input and hidden projections and adds them to the biases'
/// gradients `dbi`, `dbh`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn gru_cell_backward(
    gates: &[f32],
    ghn: &[f32],
    h: &[f32],
    dhs: &[f32],
    dh: &mut [f32],
    dgi: &mut [f32],
    dgh: &mut [f32],
    dbi: &mut [f32],
    dbh: &mut [f32],
) {
    let hr = h.len();
    let (dgi, dgh) = (&mut dgi[..3 * hr], &mut dgh[..3 * hr]);
    let (r, rest) = gates.split_at(hr);
    let (z, nn) = rest.split_at(hr);
    let (dgi_r, rest) = dgi.split_at_mut(hr);
    let (dgi_z, dgi_n) = rest.split_at_mut(hr);
    let (dgh_r, rest) = dgh.split_at_mut(hr);
    let (dgh_z, dgh_n) = rest.split_at_mut(hr);
    // every slice exactly hr long (3·hr for the biases), so that the loops vectorise
    let (nn, ghn, dhs, dh) = (&nn[..hr], &ghn[..hr], &dhs[..hr], &mut dh[..hr]);
    let (dgi_n, dgh_n) = (&mut dgi_n[..hr], &mut dgh_n[..hr]);
    let (dbi, dbh) = (&mut dbi[..3 * hr], &mut dbh[..3 * hr]);
    for k in 0..hr {
        let d = dh[k] + dhs[k];
        let dn = d * (1.0 - z[k]);
        let dz = d * (h[k] - nn[k]);
        let dan = dn * (1.0 - nn[k] * nn[k]);
        let dr = dan * ghn[k];
        let dar = dr * r[k] * (1.0 - r[k]);
        let daz = dz * z[k] * (1.0 - z[k]);
        dgi_r[k] = dar;
        dgi_z[k] = daz;
        dgi_n[k] = dan;
        dgh_r[k] = dar;
        dgh_z[k] = daz;
        dgh_n[k] = dan * r[k];
        dh[k] = d * z[k];
    }
    for k in 0..3 * hr {
        dbi[k] += dgi[k];
        dbh[k] += dgh[k];
    }
}
