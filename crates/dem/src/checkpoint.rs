//! Exact save/restore of the whole simulation state: particles (incl. forces of the last
//! evaluation), contact histories of pairs and walls, the neighbour list, wall vibration phase,
//! random state and step counter. A restored run is bit-identical to the uninterrupted one.
//!
//! Format (version 2): 8-byte magic `GBDEMCK2`, the payload length (u64, little endian), the CRC-32
//! (IEEE, as zlib/PNG) of the payload (u32, little endian), then the payload: the state in bincode 1
//! (little endian, f64 bit-exact). The length and checksum are checked before anything is
//! deserialised, so a damaged or truncated file is refused instead of being restored with a changed
//! state; deserialisation is bounded by the payload length, so a corrupt length field inside the
//! payload cannot make the reader allocate more than the file holds. Version 1 (`GBDEMCK1` followed
//! directly by the payload, no checksum) is still read, with the same bound.

use bincode::Options;

use crate::error::DemError;
use crate::neighbors::PairList;
use crate::pipeline::{Simulation, State};

/// Serde adapter storing a value as JSON text (f64 round trip exact: serde_json
/// `float_roundtrip`).
pub(crate) mod json_text {
    use serde::{de::DeserializeOwned, Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<T: Serialize, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        let text = serde_json::to_string(v).map_err(serde::ser::Error::custom)?;
        s.serialize_str(&text)
    }

    pub fn deserialize<'de, T: DeserializeOwned, D: Deserializer<'de>>(
        d: D,
    ) -> Result<T, D::Error> {
        let text = String::deserialize(d)?;
        serde_json::from_str(&text).map_err(serde::de::Error::custom)
    }
}

const MAGIC: &[u8; 8] = b"GBDEMCK2";
const MAGIC_V1: &[u8; 8] = b"GBDEMCK1";
/// Bytes before the payload in version 2: magic, length, CRC-32.
const HEADER: usize = 8 + 8 + 4;

impl Simulation {
    /// Serialise the whole state (format version 2, with length and CRC-32 of the payload).
    pub fn checkpoint(&self) -> Vec<u8> {
        let state = self.state_for_save();
        let payload =
            bincode::serialize(&state).expect("serialising the state into memory cannot fail");
        let mut out = Vec::with_capacity(HEADER + payload.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// Rebuild a simulation from [`Simulation::checkpoint`] bytes (version 2, or version 1 without a
    /// checksum). Damaged bytes give [`DemError::Checkpoint`], never a changed state.
    pub fn restore(bytes: &[u8]) -> Result<Self, DemError> {
        let payload = checked_payload(bytes)?;
        let state: State = bincode::DefaultOptions::new()
            .with_fixint_encoding()
            .allow_trailing_bytes()
            .with_limit(payload.len() as u64)
            .deserialize(payload)
            .map_err(|e| {
                DemError::Checkpoint(format!("corrupt or incompatible checkpoint: {e}"))
            })?;
        state.cfg.validate()?;
        consistent(&state)?;
        Ok(Simulation::from_state(state))
    }
}

/// Every length and index the rebuilt simulation relies on, checked before it is built: a checkpoint
/// that passed its checksum may still come from another program or another version.
fn consistent(state: &State) -> Result<(), DemError> {
    let bad = |what: &str| {
        Err(DemError::Checkpoint(format!(
            "inconsistent checkpoint: {what}"
        )))
    };
    let p = &state.particles;
    let n = p.len();
    let cols = [
        p.id.len(),
        p.material.len(),
        p.x.len(),
        p.v.len(),
        p.omega.len(),
        p.f.len(),
        p.torque.len(),
        p.radius.len(),
        p.mass.len(),
        p.inv_mass.len(),
        p.inv_inertia.len(),
    ];
    if cols.iter().any(|&c| c != n) {
        return bad("particle columns of different lengths");
    }
    let n_mat = state.cfg.materials.len();
    if p.material.iter().any(|&m| m as usize >= n_mat) {
        return bad("a particle's material index is beyond the materials");
    }
    let off = &state.pair_offsets;
    if off.is_empty()
        || off.len() > n + 1
        || off[0] != 0
        || off.windows(2).any(|w| w[1] < w[0])
        || *off.last().unwrap() != state.pair_partners.len()
        || state.hist.len() != state.pair_partners.len()
        || state.pair_partners.iter().any(|&j| j as usize >= n)
    {
        return bad("neighbour list");
    }
    // the lists are built with each pair in the row of its lower index; the force evaluation
    // relies on it (pipeline::sweep), `build_indices` asserts it
    if !PairList::partners_above_rows(off, &state.pair_partners) {
        return bad("neighbour list with a partner not above its owner");
    }
    let nw = crate::walls::Walls::from_container(&state.cfg.container).len();
    if state.wall_hist.len() != n * nw {
        return bad("wall contact histories do not match the particles");
    }
    if !(state.x_build.is_empty() || state.x_build.len() == n) {
        return bad("neighbour-list build positions do not match the particles");
    }
    Ok(())
}

/// The payload of checkpoint bytes after checking magic, length and CRC-32.
fn checked_payload(bytes: &[u8]) -> Result<&[u8], DemError> {
    if bytes.len() >= MAGIC_V1.len() && &bytes[..MAGIC_V1.len()] == MAGIC_V1 {
        return Ok(&bytes[MAGIC_V1.len()..]);
    }
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(DemError::Checkpoint(
            "not a gravelbed engine checkpoint (missing magic `GBDEMCK2`)".to_string(),
        ));
    }
    if bytes.len() < HEADER {
        return Err(DemError::Checkpoint(format!(
            "truncated checkpoint: {} bytes, shorter than its {HEADER}-byte header",
            bytes.len()
        )));
    }
    let len = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    let crc = u32::from_le_bytes(bytes[16..20].try_into().expect("4 bytes"));
    let payload = &bytes[HEADER..];
    if len != payload.len() as u64 {
        return Err(DemError::Checkpoint(format!(
            "truncated or damaged checkpoint: the header announces {len} bytes of state, the file holds {}",
            payload.len()
        )));
    }
    let got = crc32fast::hash(payload);
    if got != crc {
        return Err(DemError::Checkpoint(format!(
            "damaged checkpoint: CRC-32 of the state is {got:08x}, the header records {crc:08x}"
        )));
    }
    Ok(payload)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Container, MaterialParams, Region, RollingModel, SimConfig};

    /// A checkpoint whose neighbour list has a pair in the row of its higher index (a forged
    /// or foreign file with a valid checksum) is refused with a checkpoint error, before the
    /// restored simulation is built (whose evaluation would rely on the order).
    #[test]
    fn a_pair_in_its_higher_row_is_refused() {
        let cfg = SimConfig {
            materials: vec![MaterialParams::table1()],
            wall_material: 0,
            rolling_model: RollingModel::None,
            container: Container::Box {
                lo: [0.0; 3],
                hi: [0.05; 3],
                open_top: false,
                periodic: Vec::new(),
            },
            gravity: [0.0, 0.0, -9.81],
            fluid: None,
            dt: 1e-5,
            seed: 7,
            limit_force: false,
            max_overlap_fraction: None,
            skin: None,
        };
        let mut sim = Simulation::new(cfg).unwrap();
        let region = Region::Box {
            lo: [0.0; 3],
            hi: [0.05; 3],
        };
        sim.insert_random(&[0.004; 40], &[0; 40], &region, 2000, [0.0; 3])
            .unwrap();
        sim.run(200).unwrap();
        let mut state = sim.state_for_save();
        assert!(consistent(&state).is_ok());
        // the first row with a pair: move its first partner below the row
        let row = (0..state.pair_offsets.len() - 1)
            .find(|&i| state.pair_offsets[i + 1] > state.pair_offsets[i] && i > 0)
            .expect("a row with pairs above row 0");
        state.pair_partners[state.pair_offsets[row]] = 0;
        let payload = bincode::serialize(&state).unwrap();
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        match Simulation::restore(&bytes) {
            Err(DemError::Checkpoint(m)) => assert!(m.contains("not above its owner"), "{m}"),
            Err(e) => panic!("another error: {e}"),
            Ok(_) => panic!("restored"),
        }
    }
}
