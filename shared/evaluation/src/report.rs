//! A table as people read it: `table.md` and the success-against-time chart.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::settings::RunSettings;
use crate::shard::Shard;
use crate::table::{Interval, PairedDiff, Table};

/// `table.md`: the paper's protocol, the pairs, all tasks with the planning times, the
/// pick-ups from a settle, and the failures by cause.
pub fn markdown(table: &Table, record: &RunSettings) -> String {
    let f = |v: Option<f64>| v.map(|x| format!("{x:.1}")).unwrap_or_else(|| "-".into());
    let split = world::seed::Split::of(record.seed_base).name();
    let mut s = format!(
        "Regime: {}, {} world. Scene seeds from {} (the {split} split), {} settings x {} seeds, K = {}.\n\n",
        record.regime, record.world, record.seed_base, table.settings, record.seeds, record.sampler.steps
    );
    if record.shard != Shard::WHOLE {
        s = format!(
            "Shard {} of the run: 1 in {} of its episodes (`reorient eval --merge` joins the shards).\n{s}",
            record.shard, record.shard.count
        );
    }
    let ci = |v: Option<Interval>| v.map_or_else(|| "-".into(), |[low, high]| format!("{low:.1}-{high:.1}"));
    s += &format!(
        "The paper's protocol: the tasks every seed of every planner needed a reorientation for \
         (one set for all planners), one reorientation, a task solved if any of its {} seeds \
         solved it; 95% intervals by bootstrap over tasks.\n\n",
        record.seeds
    );
    s += "| planner | tasks | reorient % | place % | overall % | overall 95% interval |\n|---|---|---|---|---|---|\n";
    for p in &table.planners {
        let pp = &p.paper_protocol;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            p.planner,
            pp.tasks,
            f(Some(pp.reorient_pct)),
            f(Some(pp.place_pct)),
            f(Some(pp.overall_pct)),
            ci(pp.ci95.overall),
        );
    }
    s += "\nEach pair on the same tasks (b - a, percentage points, paired bootstrap interval; McNemar's \
          exact p over the tasks only one solved). \"Ahead\" only where the interval excludes 0.\n\n\
          | a | b | protocol: tasks | only a | only b | b - a | 95% interval | p | all tasks: b - a | 95% interval | p |\n\
          |---|---|---|---|---|---|---|---|---|---|---|\n";
    for d in &table.paired {
        let (pp, all) = (d.paper_protocol.as_ref(), d.all_tasks.as_ref());
        let count = |v: Option<&PairedDiff>, n: fn(&PairedDiff) -> usize| {
            v.map_or("null".into(), |d| n(d).to_string())
        };
        let p_of = |v: Option<&PairedDiff>| v.map_or("-".into(), |d| format!("{:.3}", d.p));
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            d.a,
            d.b,
            count(pp, |d| d.tasks),
            count(pp, |d| d.a_only),
            count(pp, |d| d.b_only),
            f(pp.map(|d| d.diff_pct)),
            ci(pp.map(|d| d.ci95)),
            p_of(pp),
            f(all.map(|d| d.diff_pct)),
            ci(all.map(|d| d.ci95)),
            p_of(all),
        );
    }
    s += &format!(
        "\nAll tasks, up to 3 reorientations (a pick-up from a settle no regrasp served), a task solved \
         if any seed solved it; planning time of the planned episodes, then of all (a failed \
         episode's until the planner gave up), and the share of all episodes decided within the \
         {:.0} ms budget: a plan in time, or a planner that gave up in time (an episode that \
         planned for longer failed, `{}`):\n\n",
        table.budget_ms,
        crate::table::OVER_BUDGET
    );
    s += "| planner | reorient % | place % | overall % | overall 95% interval | single-seed % | planning ms mean | p50 | p99 | all p50 | all p99 | decided within budget % | perception | grasps | sampling | motion planning | foresight |\n";
    s += "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    let mut again = String::from(
        "\nPicked up again from a settle no regrasp served (`episode::MAX_REORIENTATIONS`); without \
         that, one reorientation per episode as in the paper:\n\n\
         | planner | episodes picked up again % | replanning ms mean | overall %, one reorientation | single-seed %, one reorientation |\n\
         |---|---|---|---|---|\n",
    );
    for p in &table.planners {
        let (t, st, all) = (&p.planning_ms, &p.stage_ms_mean, &p.planning_ms_all_episodes);
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            p.planner,
            f(Some(p.reorient_pct)),
            f(Some(p.place_pct)),
            f(Some(p.overall_pct)),
            ci(p.overall_ci95),
            f(Some(p.single_seed_pct)),
            f(t.mean),
            f(t.p50),
            f(t.p99),
            f(all.p50),
            f(all.p99),
            f(Some(all.within_budget_pct)),
            f(st.perception),
            f(st.grasps),
            f(st.sampling),
            f(st.motion_planning),
            f(st.foresight),
        );
        again += &format!(
            "| {} | {} | {} | {} | {} |\n",
            p.planner,
            f(Some(p.picked_up_again_pct)),
            f(p.replanning_ms_mean),
            f(Some(p.overall_one_reorientation_pct)),
            f(Some(p.single_seed_one_reorientation_pct)),
        );
    }
    let mut causes = String::from("\nFailures by cause (episodes):\n\n| planner | failures |\n|---|---|\n");
    for p in &table.planners {
        let list: Vec<String> = p.failures.iter().map(|c| format!("{} {}", c.failure, c.episodes)).collect();
        causes += &format!("| {} | {} |\n", p.planner, list.join(", "));
    }
    s + &again + &causes
}

/// Overall success against planning time (all tasks): per planner with planned episodes a dot
/// at (planning p50, overall %), a bar from it to the p99 and one across the success's 95%
/// interval; one colour per planner, named in the legend.
pub struct SuccessChart {
    points: Vec<PlannerPoint>,
    t_max: f64,
    budget_ms: f64,
}

struct PlannerPoint {
    name: String,
    p50: f64,
    p99: f64,
    pct: f64,
    ci95: Option<Interval>,
}

impl SuccessChart {
    pub fn of(table: &Table) -> Self {
        let points: Vec<PlannerPoint> = table
            .planners
            .iter()
            .filter_map(|p| {
                Some(PlannerPoint {
                    name: p.planner.clone(),
                    p50: p.planning_ms.p50?,
                    p99: p.planning_ms.p99?,
                    pct: p.overall_pct,
                    ci95: p.overall_ci95,
                })
            })
            .collect();
        let t_max = points.iter().map(|p| p.p99).fold(table.budget_ms, f64::max) * 1.05;
        SuccessChart { points, t_max, budget_ms: table.budget_ms }
    }
}

impl plot::Chart for SuccessChart {
    fn size(&self) -> (u32, u32) {
        (640, 400)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> plot::DrawResult<DB> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("Overall success against planning time, all tasks", (plot::FONT, 16))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..self.t_max, 0.0..100.0)?;
        chart
            .configure_mesh()
            .x_desc("planning time, ms (dot p50, bar to p99)")
            .y_desc("overall success, % (bar: 95% interval)")
            .x_label_formatter(&|ms| format!("{ms:.0}"))
            .y_label_formatter(&|pct| format!("{pct:.0}"))
            .label_style((plot::FONT, 12))
            .axis_desc_style((plot::FONT, 13))
            .draw()?;
        let budget = self.budget_ms;
        chart
            .draw_series(DashedLineSeries::new([(budget, 0.0), (budget, 100.0)], 6, 4, RED.stroke_width(2)))?
            .label(format!("budget {budget:.0} ms"))
            .legend(|(x, y)| PathElement::new(vec![(x - 8, y), (x + 8, y)], RED.stroke_width(2)));
        for (i, p) in self.points.iter().enumerate() {
            let c = plot::colour(i);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(p.p50, p.pct), (p.p99, p.pct)],
                c.stroke_width(2),
            )))?;
            if let Some([low, high]) = p.ci95 {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(p.p50, low), (p.p50, high)],
                    c.stroke_width(1),
                )))?;
            }
            chart
                .draw_series(std::iter::once(Circle::new((p.p50, p.pct), 5, c.filled())))?
                .label(format!("{} {:.1}%", p.name, p.pct))
                .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
        }
        plot::legend(&mut chart, SeriesLabelPosition::LowerRight, 12)?;
        Ok(())
    }
}
