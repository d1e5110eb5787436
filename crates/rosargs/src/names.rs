//! ROS name rules: expanding a relative or private topic name in a node's
//! namespace, and matching a params-file node key against a node's fully
//! qualified name.

/// Expands a topic name to an absolute one: `~/x` → `/ns/node/x`, `x` →
/// `/ns/x`, `/x` stays.
pub fn expand_name(name: &str, node_name: &str, ns: &str) -> String {
    let ns = ns.trim_end_matches('/');
    if let Some(rest) = name.strip_prefix('~') {
        let rest = rest.trim_start_matches('/');
        return if rest.is_empty() { format!("{ns}/{node_name}") } else { format!("{ns}/{node_name}/{rest}") };
    }
    if name.starts_with('/') {
        return name.to_string();
    }
    format!("{ns}/{name}")
}

/// Does a params-file node key (`/**`, `/ns/*`, `node`, `/**/node`) match the
/// node's fully qualified name (`/ns/node`)?
pub fn node_key_matches(key: &str, fqn: &str) -> bool {
    let key = if key.starts_with('/') { key.to_string() } else { format!("/{key}") };
    let k: Vec<&str> = key.trim_start_matches('/').split('/').collect();
    let n: Vec<&str> = fqn.trim_start_matches('/').split('/').filter(|s| !s.is_empty()).collect();
    // As in rcl, a key without a leading slash is taken as absolute
    // (`dvl_gapfill` = `/dvl_gapfill`); use `/**/dvl_gapfill` for any namespace.
    fn m(k: &[&str], n: &[&str]) -> bool {
        match (k.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => m(&k[1..], n) || (!n.is_empty() && m(k, &n[1..])),
            (Some(&"*"), Some(_)) => m(&k[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => m(&k[1..], &n[1..]),
            _ => false,
        }
    }
    m(&k, &n)
}
