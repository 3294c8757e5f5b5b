//! FMI 3.0 `Float32` variables mapped as the loop's reals: read and written through
//! fmi3Get/SetFloat32 and converted (f32 → f64 exactly; f64 → f32 rounded to nearest). A call
//! whose value references are all Float64 stays one fmi3Get/SetFloat64 call.

/// An FMU's Float32 value references (FMI 3 references are unique per FMU), sorted.
#[derive(Debug, Clone, Default)]
pub(crate) struct Float32Refs(Vec<u32>);

impl Float32Refs {
    /// The scalar Float32 variables of `md`.
    pub(crate) fn of(md: &crate::model_description::ModelDescription) -> Self {
        let mut vrs: Vec<u32> = md
            .variables
            .iter()
            .filter(|v| v.kind == crate::model_description::VariableType::Float32 && !v.array)
            .map(|v| v.value_reference)
            .collect();
        vrs.sort_unstable();
        Self(vrs)
    }

    fn has(&self, vr: u32) -> bool {
        self.0.binary_search(&vr).is_ok()
    }

    /// Gets `vrs` into `values`: by `f64s` when all are Float64, else one by one.
    pub(crate) fn get(
        &self,
        vrs: &[u32],
        values: &mut [f64],
        mut f64s: impl FnMut(&[u32], &mut [f64]) -> Result<(), crate::CallError>,
        mut f32s: impl FnMut(&[u32], &mut [f32]) -> Result<(), crate::CallError>,
    ) -> Result<(), crate::CallError> {
        if self.0.is_empty() || !vrs.iter().any(|v| self.has(*v)) {
            return f64s(vrs, values);
        }
        for (vr, value) in vrs.iter().zip(values.iter_mut()) {
            if self.has(*vr) {
                let mut single = [0.0f32];
                f32s(&[*vr], &mut single)?;
                *value = f64::from(single[0]);
            } else {
                f64s(&[*vr], std::slice::from_mut(value))?;
            }
        }
        Ok(())
    }

    /// Sets `vrs` to `values`: by `f64s` when all are Float64, else one by one.
    pub(crate) fn set(
        &self,
        vrs: &[u32],
        values: &[f64],
        mut f64s: impl FnMut(&[u32], &[f64]) -> Result<(), crate::CallError>,
        mut f32s: impl FnMut(&[u32], &[f32]) -> Result<(), crate::CallError>,
    ) -> Result<(), crate::CallError> {
        if self.0.is_empty() || !vrs.iter().any(|v| self.has(*v)) {
            return f64s(vrs, values);
        }
        for (vr, value) in vrs.iter().zip(values) {
            if self.has(*vr) {
                f32s(&[*vr], &[*value as f32])?;
            } else {
                f64s(&[*vr], std::slice::from_ref(value))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float64_calls_stay_batched_and_float32_ones_are_converted() {
        let refs = Float32Refs(vec![3]);
        let mut calls = Vec::new();
        let mut values = [0.0; 3];
        refs.get(
            &[0, 3, 1],
            &mut values,
            |v, out| {
                calls.push(format!("f64 {v:?}"));
                out.fill(1.5);
                Ok(())
            },
            |_, out| {
                out[0] = 0.1f32;
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(values, [1.5, f64::from(0.1f32), 1.5]);
        assert_eq!(calls, ["f64 [0]", "f64 [1]"]);
        let mut batched = 0;
        refs.get(
            &[0, 1],
            &mut values,
            |_, _| {
                batched += 1;
                Ok(())
            },
            |_, _| Err(crate::CallError::NoFloat32),
        )
        .unwrap();
        assert_eq!(batched, 1);
        let mut set = Vec::new();
        refs.set(
            &[3],
            &[0.1],
            |_, _| Err(crate::CallError::NoFloat32),
            |_, v| {
                set.push(v[0]);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(set, [0.1f32]);
    }
}
