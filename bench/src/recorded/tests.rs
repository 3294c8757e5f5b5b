use super::*;

fn write(text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!(
        "hil-recorded-{}-{}.csv",
        std::process::id(),
        text.len()
    ));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn tagged_rows_are_read_and_a_cut_last_row_is_left_out() {
    let path = write("# fnn-hil trajectory v1, run_id=r1\nt,x\n0,1\n0.001,NaN\n0.002,");
    let r = read_trajectory(&path, "r1").unwrap();
    assert_eq!(r.trajectory.rows(), 2);
    assert!(r.truncated_tail);
    assert!(r.trajectory.values[3].is_nan());
    let err = read_trajectory(&path, "r2").unwrap_err().to_string();
    assert!(err.contains("run r1") && err.contains("r2"), "{err}");
    std::fs::remove_file(path).unwrap();
}

#[test]
fn a_cell_that_is_no_number_is_an_error_naming_line_and_column() {
    let path = write("t,x\n0,1\n0.001,abc\n0.002,3\n");
    let err = read_csv(&path).unwrap_err().to_string();
    assert!(err.contains("line 3") && err.contains("column x"), "{err}");
    std::fs::remove_file(path).unwrap();
}

#[test]
fn a_long_run_keeps_its_judged_windows_whole_and_counts_every_row() {
    let mut text = String::from("# fnn-hil trajectory v1, run_id=r\nt,x,missed\n");
    for k in 0..1000 {
        text.push_str(&format!(
            "{},{},{}\n",
            k as f64 * 0.01,
            k,
            u8::from(k % 10 == 0)
        ));
    }
    let path = write(&text);
    let keep = Keep {
        max_rows: 100,
        tail_s: 1.0,
        window: Some([2.0, 3.0]),
        period_s: 0.01,
    };
    let (recorded, rows) = read_run(&path, "r", &keep).unwrap();
    assert_eq!(
        (rows.counts.samples, rows.counts.deadline_misses),
        (1000, 100)
    );
    let t: Vec<f64> = recorded.trajectory.column("t").unwrap().collect();
    let within = |a: f64, b: f64| {
        t.iter()
            .filter(|t| **t >= a - 1e-9 && **t <= b + 1e-9)
            .count()
    };
    assert_eq!(within(8.99, 9.99), 101, "the last second whole");
    assert_eq!(within(2.0, 3.0), 101, "the tracking window whole");
    assert!(t.len() < 320, "{} rows kept", t.len());
    check_run_id(&path, "r").unwrap();
    assert!(check_run_id(&path, "other").is_err());
    std::fs::remove_file(path).unwrap();
}

#[test]
fn a_sparse_read_keeps_the_tail_and_window_whole_and_samples_the_rest_in_order() {
    let mut text = String::from("# fnn-hil trajectory v1, run_id=s\nt,x\n");
    for k in 0..200_000u64 {
        text.push_str(&format!("{},{}\n", k as f64 * 1e-3, k));
    }
    text.push_str("200,20");
    let path = write(&text);
    let keep = Keep {
        max_rows: 1000,
        tail_s: 1.0,
        window: Some([50.0, 50.5]),
        period_s: 1e-3,
    };
    let r = read_sparse(&path, "s", &keep).unwrap();
    assert!(r.truncated_tail);
    let t: Vec<f64> = r.trajectory.column("t").unwrap().collect();
    let x: Vec<f64> = r.trajectory.column("x").unwrap().collect();
    assert!(t.windows(2).all(|w| w[0] < w[1]), "in time order");
    assert!(
        t.iter().zip(&x).all(|(t, x)| (t * 1e3 - x).abs() < 1e-6),
        "whole rows"
    );
    assert_eq!(*t.last().unwrap(), 199.999);
    let within = |a: f64, b: f64| t.iter().filter(|t| **t >= a && **t <= b).count();
    assert_eq!(within(199.0 - 1e-9, 200.0), 1000, "the last second whole");
    assert_eq!(within(50.0 - 1e-9, 50.5 + 1e-9), 501, "the window whole");
    assert!(t.len() > 5000 && t.len() < 13_000, "{} rows", t.len());
    assert!(read_sparse(&path, "other", &keep).is_err());
    std::fs::remove_file(path).unwrap();
}

#[test]
fn max_abs_propagates_nan() {
    assert!(max_abs([1.0, f64::NAN, 2.0].into_iter()).is_nan());
    assert_eq!(max_abs([1.0, -3.0].into_iter()), 3.0);
}

#[test]
fn a_late_answer_to_the_sample_a_signal_cut_short_counts_as_cut_short() {
    // The last two rows of an interrupted run: its last answer came 3.3 ms late, after the stop.
    let columns: Vec<String> = ["t", "theta_dot", "theta"]
        .into_iter()
        .chain(plant_sim::node::BOOKKEEPING)
        .map(String::from)
        .collect();
    let rows = [
        [
            1.026, 0.16, -0.25, 0.0169, 0.0168, 27451.0, 451.0, 0.0, 611.0, 0.0, 0.0, 0.0, 0.0,
            27451.0, 0.0,
        ],
        [
            1.027,
            0.16,
            -0.25,
            0.0168,
            f64::NAN,
            3273055.0,
            2403.0,
            0.0,
            1364.0,
            1.0,
            0.0,
            0.0,
            0.0,
            f64::INFINITY,
            0.0,
        ],
    ];
    let mut counter = RowCounter::new(&columns, 1e-3);
    rows.iter().for_each(|row| counter.add(row));
    let rows = counter.finish();
    assert_eq!((rows.counts.answered, rows.counts.cut_short), (1, 1));
    assert_eq!(rows.counts.late_commands, 1);
    assert_eq!(rows.delay_mismatches, 0);
}
