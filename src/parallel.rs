//! Work split over a few scoped threads so that the result never depends on how many:
//! each item (or row) is computed alone and lands where a single thread would put it.
//! The trackers and the camera's degradation use it on the cores the renderer leaves idle
//! between frames.

/// Most threads one call uses.
pub const MAX_THREADS: usize = 4;

/// Fewest items (or rows) worth handing to a second thread.
pub const MIN_ITEMS_PER_THREAD: usize = 8;

/// The threads a call may use: the machine's cores, at most [`MAX_THREADS`]. Asked of the
/// system once per process (the answer reads the scheduler's affinity and the cgroup's
/// quota, about 25 µs a call).
pub fn threads() -> usize {
    static THREADS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *THREADS.get_or_init(|| {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(MAX_THREADS)
    })
}

/// `f` of every item, in order, the items split into contiguous runs over up to `threads`
/// threads (fewer when there are fewer than [`MIN_ITEMS_PER_THREAD`] items per thread).
pub fn map_on_threads<T: Sync, R: Send>(
    threads: usize,
    items: &[T],
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let threads = threads.min(items.len() / MIN_ITEMS_PER_THREAD).max(1);
    if threads == 1 {
        return items.iter().map(&f).collect();
    }
    let run = items.len().div_ceil(threads);
    let f = &f;
    let map = move |chunk: &[T]| chunk.iter().map(f).collect::<Vec<R>>();
    std::thread::scope(|scope| {
        // A run whose thread the system refuses is computed here instead.
        let pending: Vec<Result<_, Vec<R>>> = items
            .chunks(run)
            .skip(1)
            .map(|chunk| {
                std::thread::Builder::new()
                    .spawn_scoped(scope, move || map(chunk))
                    .map_err(|_| map(chunk))
            })
            .collect();
        let mut out = map(&items[..run]);
        for p in pending {
            match p {
                // A panic in `f` is a bug; resume it on this thread.
                Ok(h) => out.extend(h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))),
                Err(done) => out.extend(done),
            }
        }
        out
    })
}

/// `f(first_row, block)` over `data` cut into blocks of whole rows of `row_len` values,
/// one contiguous block per thread, up to `threads` of them (fewer when there are fewer
/// than [`MIN_ITEMS_PER_THREAD`] rows per thread); `first_row` is the block's first row.
pub fn rows_on_threads<T: Send>(
    threads: usize,
    data: &mut [T],
    row_len: usize,
    f: impl Fn(usize, &mut [T]) + Sync,
) {
    let rows = data.len().checked_div(row_len).unwrap_or(0);
    let threads = threads.min(rows / MIN_ITEMS_PER_THREAD).max(1);
    if threads == 1 {
        f(0, data);
        return;
    }
    let per = rows.div_ceil(threads);
    let f = &f;
    let block_len = per * row_len;
    let refused: Vec<usize> = std::thread::scope(|scope| {
        let mut blocks = data.chunks_mut(block_len).enumerate();
        let first = blocks.next();
        let refused = blocks
            .filter_map(|(i, block)| {
                let spawned =
                    std::thread::Builder::new().spawn_scoped(scope, move || f(i * per, block));
                spawned.is_err().then_some(i)
            })
            .collect();
        if let Some((_, block)) = first {
            f(0, block);
        }
        refused
    });
    // A block whose thread the system refused is done here, once the others are.
    for i in refused {
        let end = ((i + 1) * block_len).min(data.len());
        f(i * per, &mut data[i * block_len..end]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Results come back in order and complete whatever the number of threads, including
    /// runs that do not divide the items evenly and more threads than runs.
    #[test]
    fn maps_keep_the_order_for_any_number_of_threads() {
        for n in [0, 1, 7, 8, 17, 37, 64] {
            let items: Vec<u64> = (0..n).collect();
            let want: Vec<u64> = items.iter().map(|v| v * v + 3).collect();
            for threads in 1..=6 {
                let got = map_on_threads(threads, &items, |v| v * v + 3);
                assert_eq!(got, want, "{n} items on {threads} threads");
            }
        }
    }

    /// Every row is visited once, with its own index, whatever the number of threads.
    #[test]
    fn rows_are_each_visited_once_with_their_index() {
        for rows in [0usize, 1, 9, 16, 17, 50] {
            let row_len = 3;
            let want: Vec<usize> = (0..rows * row_len).map(|i| i / row_len + 1).collect();
            for threads in 1..=6 {
                let mut data = vec![0usize; rows * row_len];
                rows_on_threads(threads, &mut data, row_len, |first, block| {
                    for (k, v) in block.iter_mut().enumerate() {
                        *v += first + k / row_len + 1;
                    }
                });
                assert_eq!(data, want, "{rows} rows on {threads} threads");
            }
        }
    }
}
