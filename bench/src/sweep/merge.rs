//! `hil sweep-merge`: the shards of one sweep, computed anywhere, joined into its whole map.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{
    bad, read_definition, table, write_definition, DefinitionFile, PointResult, SweepError,
    SweepReport,
};

/// Joins the sweep folders `inputs` (shards of one sweep, or partial runs of it) into `out`:
/// sweep-definition.json, sweep.csv in index order, and the report. Every point of the sweep
/// must be in some input; a point in two inputs must have the same result in both.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<(SweepReport, DefinitionFile), SweepError> {
    write(gather(inputs)?, out)
}

/// Every point of one sweep, read from its shards and checked whole: nothing written yet.
pub struct Gathered {
    definition: super::Definition,
    points: Vec<PointResult>,
    total: usize,
}

/// Reads and checks the shards of one sweep (the same definition, points that agree, none
/// missing), before anything is written.
pub fn gather(inputs: &[PathBuf]) -> Result<Gathered, SweepError> {
    let first = inputs
        .first()
        .ok_or_else(|| bad("nothing to merge: give the sweep folders"))?;
    let definition = read_definition(first)?.definition;
    let mut points: BTreeMap<usize, (PointResult, &Path)> = BTreeMap::new();
    for dir in inputs {
        let file = read_definition(dir)?;
        if file.definition != definition {
            return Err(bad(format!(
                "{} is another sweep than {} (scenario, keys, measure or draws differ)",
                dir.display(),
                first.display()
            )));
        }
        for r in table::read(dir, &definition, false)? {
            if let Some((earlier, from)) = points.get(&r.index) {
                if *earlier != r {
                    return Err(bad(format!(
                        "point {} differs between {} and {}",
                        r.index,
                        from.display(),
                        dir.display()
                    )));
                }
                continue;
            }
            points.insert(r.index, (r, dir));
        }
    }
    let total = definition.points()?.len();
    let missing: Vec<usize> = (0..total).filter(|i| !points.contains_key(i)).collect();
    if !missing.is_empty() {
        let first: Vec<String> = missing.iter().take(10).map(usize::to_string).collect();
        return Err(bad(format!(
            "incomplete: {} of {total} points are in none of the inputs (first: {}); run their \
             shards, or finish an interrupted one with hil sweep --resume DIR",
            missing.len(),
            first.join(", ")
        )));
    }
    let points = points.into_values().map(|(r, _)| r).collect();
    Ok(Gathered {
        definition,
        points,
        total,
    })
}

/// Writes a gathered sweep into `out` as one whole sweep.
pub fn write(gathered: Gathered, out: &Path) -> Result<(SweepReport, DefinitionFile), SweepError> {
    let Gathered {
        definition,
        points,
        total,
    } = gathered;
    let file = DefinitionFile {
        definition,
        shard: None,
    };
    write_definition(out, &file)?;
    let csv = table::Table::create(out, &file.definition)?;
    for r in &points {
        csv.push(r)?;
    }
    Ok((SweepReport::new(&file, total, points), file))
}
