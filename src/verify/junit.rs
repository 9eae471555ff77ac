//! The suite's results as JUnit XML, the format CI systems read test results in (GitLab's
//! and Jenkins' JUnit reports, GitHub test reporters): a `testsuites` document with one
//! `testsuite` per case and one `testcase` per gate. A gate that fails, or an expected
//! failure that passes, is a `failure` with the metric, value, threshold and reason; an
//! expected failure that fails as expected is `skipped` with its reason; a case that stopped
//! with an error has an `error` test case of its own.

use super::{CaseResult, GateResult};
use crate::output::xml_escape as escape;
use std::fmt::Write as _;

/// The JUnit XML of `results`, under the suite name `name` (e.g. `sphdiff verify --quick`),
/// with the machine and command line (`run`) as properties of every suite.
pub fn junit(results: &[CaseResult], name: &str, run: &super::RunInfo) -> String {
    let count = |f: &dyn Fn(&GateResult) -> bool| -> usize {
        results
            .iter()
            .flat_map(|r| &r.gates)
            .filter(|g| f(g))
            .count()
    };
    let errors = results.iter().filter(|r| r.error.is_some()).count();
    let tests = count(&|_| true) + errors;
    let failures = count(&|g| g.unexpected);
    let skipped = count(&|g| g.gate.expected_failure && !g.passed);
    let seconds: f64 = results.iter().map(|r| r.seconds).sum();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    // Writing to a String cannot fail.
    let _ = writeln!(
        x,
        "<testsuites name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{seconds:.3}\">",
        escape(name)
    );
    for r in results {
        suite(&mut x, r, run);
    }
    x.push_str("</testsuites>\n");
    x
}

/// The JUnit XML of a run refused as bad input (exit 2, nothing run): one test case with an
/// `error` whose message is the refusal, so a CI reporter shows why rather than a missing file.
pub fn junit_refusal(why: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"sphdiff verify (refused)\" tests=\"1\" failures=\"0\" errors=\"1\" skipped=\"0\" time=\"0\">\n  <testsuite name=\"configuration\" tests=\"1\" failures=\"0\" errors=\"1\" skipped=\"0\" time=\"0\">\n    <testcase name=\"(cases load)\" classname=\"sphdiff verify.configuration\" time=\"0\">\n      <error message=\"{}\" type=\"bad input\"/>\n    </testcase>\n  </testsuite>\n</testsuites>\n",
        escape(why)
    )
}

fn suite(x: &mut String, r: &CaseResult, run: &super::RunInfo) {
    let failures = r.gates.iter().filter(|g| g.unexpected).count();
    let skipped = r
        .gates
        .iter()
        .filter(|g| g.gate.expected_failure && !g.passed)
        .count();
    let errors = usize::from(r.error.is_some());
    let _ = writeln!(
        x,
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{:.3}\">",
        escape(&r.name),
        r.gates.len() + errors,
        r.seconds
    );
    let _ = writeln!(
        x,
        "    <properties><property name=\"study\" value=\"{}\"/><property name=\"machine\" value=\"{}\"/><property name=\"command\" value=\"{}\"/></properties>",
        escape(&r.study),
        escape(&run.machine),
        escape(&run.command)
    );
    // Reporters split a classname at its last dot (package.class): a case name's own dots
    // (hfact_1.2) would cut it.
    let class = escape(&format!("{}.{}", r.study, r.name.replace('.', "_")));
    if let Some(e) = &r.error {
        let _ = writeln!(
            x,
            "    <testcase name=\"(case runs)\" classname=\"{class}\" time=\"{:.3}\">\n      <error message=\"{}\" type=\"case error\"/>\n    </testcase>",
            r.seconds,
            escape(e)
        );
    }
    for (i, g) in r.gates.iter().enumerate() {
        // Two gates on one metric are two test cases: the second and later carry their
        // position among that metric's gates, so a reporter does not merge them.
        let nth = r.gates[..i]
            .iter()
            .filter(|h| h.gate.metric == g.gate.metric)
            .count();
        let name = if nth == 0 {
            g.gate.metric.clone()
        } else {
            format!("{} [{}]", g.gate.metric, nth + 1)
        };
        let _ = write!(
            x,
            "    <testcase name=\"{}\" classname=\"{class}\" time=\"0\"",
            escape(&name)
        );
        match verdict(g) {
            None => x.push_str("/>\n"),
            Some(body) => {
                let _ = writeln!(x, ">\n      {body}\n    </testcase>");
            }
        }
    }
    x.push_str("  </testsuite>\n");
}

/// The child element of a gate's test case: none when it passes as it should.
fn verdict(g: &GateResult) -> Option<String> {
    let gate = &g.gate;
    let value = g
        .value
        .map_or("missing".to_string(), |v| format!("{v:.6e}"));
    let bounds: Vec<String> = [
        ("min", gate.min),
        ("max", gate.max),
        ("abs_max", gate.abs_max),
    ]
    .iter()
    .filter_map(|(k, v)| v.map(|v| format!("{k} {v:e}")))
    .collect();
    let what = format!(
        "{} = {value} against {}",
        gate.metric,
        if bounds.is_empty() {
            "no bound".to_string()
        } else {
            bounds.join(", ")
        }
    );
    if g.unexpected {
        let (kind, message) = if g.passed {
            (
                "unexpected pass",
                format!("{what}: an expected failure passes ({})", gate.reason),
            )
        } else {
            ("gate", format!("{what}: fails the gate ({})", gate.reason))
        };
        Some(format!(
            "<failure message=\"{}\" type=\"{kind}\">{}</failure>",
            escape(&message),
            escape(&gate.reason)
        ))
    } else if gate.expected_failure {
        Some(format!(
            "<skipped message=\"{}\"/>",
            escape(&format!("expected failure ({what}): {}", gate.reason))
        ))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escape_leaves_no_markup_and_no_forbidden_characters() {
        let e = escape("a<b & \"c\" 'd'\u{1}\n");
        assert_eq!(e, "a&lt;b &amp; &quot;c&quot; &apos;d&apos;\u{FFFD}&#10;");
    }
}
