//! Reading .rrd files back with rerun's own decoder (shared by the recording tests).
#![allow(dead_code)]

use rerun::log::Chunk;
use rerun::{ChunkStore, ChunkStoreConfig, ComponentIdentifier, EntityPath, StoreKind};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

/// The recording store of an .rrd file, decoded with rerun's own decoder, and whether a
/// blueprint came with it.
pub fn read_back(path: &Path) -> (ChunkStore, bool) {
    let mut f = std::fs::File::open(path).unwrap();
    let stores = ChunkStore::from_rrd_reader(&ChunkStoreConfig::ALL_DISABLED, &mut f).unwrap();
    let has_blueprint = stores.keys().any(|id| id.kind() == StoreKind::Blueprint);
    let rec = stores
        .into_iter()
        .find(|(id, _)| id.kind() == StoreKind::Recording)
        .expect("a recording store")
        .1;
    (rec, has_blueprint)
}

pub fn chunks_by_entity(store: &ChunkStore) -> BTreeMap<EntityPath, Vec<Arc<Chunk>>> {
    let mut m: BTreeMap<EntityPath, Vec<Arc<Chunk>>> = BTreeMap::new();
    for c in store.iter_physical_chunks() {
        m.entry(c.entity_path().clone())
            .or_default()
            .push(c.clone());
    }
    m
}

/// (time, values of the row) of `component` on `timeline`, sorted by time.
pub fn rows<T: Copy>(
    chunks: &[Arc<Chunk>],
    timeline: &str,
    component: ComponentIdentifier,
    slice: impl Fn(&Chunk) -> Vec<Vec<T>>,
) -> Vec<(i64, Vec<T>)> {
    let tl = rerun::TimelineName::try_new(timeline).unwrap();
    let mut out = Vec::new();
    for c in chunks {
        let times: Vec<i64> = c
            .iter_component_indices(tl, component)
            .map(|(t, _)| t.as_i64())
            .collect();
        let vals = slice(c);
        assert_eq!(times.len(), vals.len());
        out.extend(times.into_iter().zip(vals));
    }
    out.sort_by_key(|r| r.0);
    out
}

pub fn scalars(chunks: &[Arc<Chunk>], timeline: &str) -> Vec<(i64, Vec<f64>)> {
    let comp = rerun::Scalars::descriptor_scalars().component;
    rows(chunks, timeline, comp, |c| {
        c.iter_slices::<f64>(comp).map(|s| s.to_vec()).collect()
    })
}

pub fn ep(s: &str) -> EntityPath {
    EntityPath::from(s)
}
