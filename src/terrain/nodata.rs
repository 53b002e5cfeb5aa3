//! No-data void filling: small voids from their neighbours, large voids refused.

/// A void that is too large to fill.
#[derive(Debug)]
pub(crate) struct LargeVoid {
    pub cells: usize,
    pub row: usize,
    pub col: usize,
}

/// Fills voids (`void[i] == true`) of at most `max_cells` 4-connected cells in place. Each pass
/// assigns every void cell that has valid 8-neighbours their mean, until none is left
/// (onion peeling; deterministic). A void region larger than `max_cells`, or a grid that is all
/// void, is refused.
pub(crate) fn fill_voids(
    z: &mut [f64],
    void: &[bool],
    rows: usize,
    cols: usize,
    max_cells: usize,
) -> Result<(), LargeVoid> {
    let mut seen = vec![false; z.len()];
    let mut stack = Vec::new();
    for start in 0..z.len() {
        if !void[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut size = 0usize;
        while let Some(i) = stack.pop() {
            size += 1;
            let (r, c) = (i / cols, i % cols);
            let mut visit = |j: usize| {
                if void[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if r > 0 {
                visit(i - cols);
            }
            if r + 1 < rows {
                visit(i + cols);
            }
            if c > 0 {
                visit(i - 1);
            }
            if c + 1 < cols {
                visit(i + 1);
            }
        }
        if size > max_cells || size == z.len() {
            return Err(LargeVoid {
                cells: size,
                row: start / cols,
                col: start % cols,
            });
        }
    }
    let mut missing: Vec<usize> = (0..z.len()).filter(|&i| void[i]).collect();
    let mut valid: Vec<bool> = void.iter().map(|v| !v).collect();
    while !missing.is_empty() {
        let mut updates = Vec::new();
        for &i in &missing {
            let (r, c) = ((i / cols) as isize, (i % cols) as isize);
            let (mut sum, mut n) = (0.0, 0usize);
            for dr in -1..=1 {
                for dc in -1..=1 {
                    let (rr, cc) = (r + dr, c + dc);
                    if (dr, dc) == (0, 0)
                        || rr < 0
                        || cc < 0
                        || rr >= rows as isize
                        || cc >= cols as isize
                    {
                        continue;
                    }
                    let j = rr as usize * cols + cc as usize;
                    if valid[j] {
                        sum += z[j];
                        n += 1;
                    }
                }
            }
            if n > 0 {
                updates.push((i, sum / n as f64));
            }
        }
        for &(i, v) in &updates {
            z[i] = v;
            valid[i] = true;
        }
        missing.retain(|&i| !valid[i]);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_small_void_and_refuses_large() {
        // GIVEN a 3x3 grid of 10 with a void in the centre WHEN filled THEN it becomes 10.
        let mut z = vec![10.0; 9];
        let mut void = vec![false; 9];
        void[4] = true;
        z[4] = -9999.0;
        fill_voids(&mut z, &void, 3, 3, 4).unwrap();
        assert_eq!(z[4], 10.0);
        // A 2-cell void with limit 1 is refused, naming its size.
        let mut void2 = vec![false; 9];
        void2[3] = true;
        void2[4] = true;
        let e = fill_voids(&mut z, &void2, 3, 3, 1).unwrap_err();
        assert_eq!(e.cells, 2);
    }
}
