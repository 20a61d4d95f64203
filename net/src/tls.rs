//! Who is who on a secured run: the identities a certificate can name, where
//! their files live in a certificate folder, and the access-control rules the
//! hub enforces for them. `ikt certs` writes the folder; `config` reads it.

use ikt_wire::hub::HubRange;
use ikt_wire::keys::{Key, Keys, Pattern, Presence};
use ikt_wire::types::RobotId;
use serde_json::{json, Value};
use std::fmt;
use std::path::{Path, PathBuf};

/// A participant a certificate stands for. Its common name is what zenoh's
/// access control matches, so it is derived here and nowhere else.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Identity {
    /// The world-server: publishes samples and telemetry, hears everything.
    World,
    /// A bare router (`ikt router`): routes only, publishes nothing.
    Router,
    /// A read-only watcher of the telemetry (the viewer, scripts).
    Observer,
    /// One robot: its own action and radio, its own samples.
    Robot(RobotId),
    /// A host hub (`ikt host`) for a range of robots: its own batches
    /// towards the world, for those robots only; the router they connect to.
    Hub(HubRange),
}

impl Identity {
    /// The certificate's common name (CN).
    pub fn common_name(self) -> String {
        match self {
            Identity::World => "ikt-world".into(),
            Identity::Router => "ikt-router".into(),
            Identity::Observer => "ikt-observer".into(),
            Identity::Robot(r) => format!("ikt-robot-{r}"),
            Identity::Hub(h) => format!("ikt-hub-{h}"),
        }
    }

    /// May this identity serve TLS (be the hub others connect to)?
    pub fn serves(self) -> bool {
        matches!(self, Identity::World | Identity::Router | Identity::Hub(_))
    }

    /// The identity a certificate's common name stands for (`None` for a
    /// name that is none of ours).
    pub fn from_common_name(cn: &str) -> Option<Identity> {
        let rest = cn.strip_prefix("ikt-")?;
        match rest {
            "world" => Some(Identity::World),
            "router" => Some(Identity::Router),
            "observer" => Some(Identity::Observer),
            _ => {
                let who = if let Some(r) = rest.strip_prefix("robot-") {
                    Identity::Robot(RobotId(r.parse().ok()?))
                } else {
                    let h: HubRange = rest.strip_prefix("hub-")?.parse().ok()?;
                    Identity::Hub(h)
                };
                // Only the canonical spelling (`ikt-hub-0-19`, `ikt-robot-7`), so one name has one meaning.
                (who.common_name() == cn).then_some(who)
            }
        }
    }

    /// May a session of this identity take `server` as the one it connects
    /// to? A robot: the world, a router, or a hub whose range holds it (so a
    /// hub's key can pose as a server only to robots it speaks for anyway);
    /// a hub: the world or a router; the world (behind a router): a router;
    /// an observer: the world or a router.
    pub fn may_connect_to(self, server: Identity) -> bool {
        match (self, server) {
            (Identity::Robot(r), Identity::Hub(h)) => h.contains(r),
            (Identity::World, s) => s == Identity::Router,
            (_, s) => matches!(s, Identity::World | Identity::Router),
        }
    }

    fn stem(self) -> String {
        match self {
            Identity::World => "world".into(),
            Identity::Router => "router".into(),
            Identity::Observer => "observer".into(),
            Identity::Robot(r) => format!("robot-{r}"),
            Identity::Hub(h) => format!("hub-{h}"),
        }
    }
}

impl fmt::Display for Identity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.common_name())
    }
}

/// A certificate folder: `ca.crt`, and `<who>.crt` + `<who>.key` per identity
/// (`world`, `router`, `observer`, `robot-<r>`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsDir(PathBuf);

impl TlsDir {
    /// The folder at `path` (not checked until a file is asked for).
    pub fn new(path: impl Into<PathBuf>) -> TlsDir {
        TlsDir(path.into())
    }
    /// The folder itself.
    pub fn path(&self) -> &Path {
        &self.0
    }
    /// The development CA's certificate, trusted by every participant.
    pub fn ca(&self) -> PathBuf {
        self.0.join("ca.crt")
    }
    /// The certificate of an identity.
    pub fn cert(&self, who: Identity) -> PathBuf {
        self.0.join(format!("{}.crt", who.stem()))
    }
    /// The private key of an identity.
    pub fn key(&self, who: Identity) -> PathBuf {
        self.0.join(format!("{}.key", who.stem()))
    }
    /// The three files `who` needs, or which one is missing.
    pub fn files(&self, who: Identity) -> Result<[PathBuf; 3], String> {
        let f = [self.ca(), self.cert(who), self.key(who)];
        for p in &f {
            if !p.is_file() {
                return Err(format!(
                    "{} is missing ({who} needs ca.crt and its own .crt/.key; `ikt certs {} --robots N` writes them)",
                    p.display(),
                    self.0.display()
                ));
            }
        }
        Ok(f)
    }
}

/// What a hub needs to know to authorise a run: its keys and how many robots.
#[derive(Clone, Debug)]
pub struct Guard {
    /// The run's keys.
    pub keys: Keys,
    /// Robots 0..robots have certificates that may take part.
    pub robots: u16,
    /// The host hubs that may speak for robots (the world of `--hub-ranges`):
    /// only the certificate of a planned range (`ikt-hub-0-19`) may send its
    /// hub's batches and receive its own. Empty: no hubs.
    pub hubs: Vec<HubRange>,
}

/// Every message kind zenoh's access control knows.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

fn rule(id: &str, flow: &str, messages: &[&str], keys: Vec<String>) -> Value {
    json!({ "id": id, "messages": messages, "flows": [flow], "key_exprs": keys, "permission": "allow" })
}

impl Guard {
    /// zenoh's `access_control` section for this run: deny by default; the
    /// world may do anything under `ikt/<run>/`; robot r may publish only its
    /// own action and radio keys and subscribe only to its own samples, the
    /// radio and presence; an observer may only read the telemetry. The hub
    /// enforces it per link, by the certificate's common name.
    pub fn access_control(&self) -> Value {
        let k = &self.keys;
        let all = k.whole_run();
        let radio = k.pattern(Pattern::AllRadio);
        let alive = k.all_presence();
        let telemetry = k.key(Key::Telemetry);
        let liveliness_read = ["declare_liveliness_subscriber", "liveliness_query"];
        let mut rules = vec![
            rule("world", "ingress", &ALL_MESSAGES, vec![all.clone()]),
            rule("world-out", "egress", &ALL_MESSAGES, vec![all.clone()]),
            rule("observer-in", "ingress", &["declare_subscriber"], vec![telemetry.clone()]),
            rule("observer-presence", "ingress", &liveliness_read, vec![alive.clone()]),
            rule("observer-out", "egress", &["put"], vec![telemetry]),
            rule("robot-hear", "ingress", &["declare_subscriber"], vec![radio.clone()]),
            rule("robot-presence", "ingress", &liveliness_read, vec![alive.clone()]),
            rule("robot-out", "egress", &["put"], vec![radio]),
            // Others' subscriptions and tokens: a robot's session needs them
            // to know its puts are wanted and who is alive; they carry no data.
            rule("anyone-out", "egress", &["declare_subscriber", "liveliness_token", "reply"], vec![all]),
        ];
        let mut subjects = vec![
            json!({ "id": "world", "cert_common_names": [Identity::World.common_name()] }),
            json!({ "id": "observer", "cert_common_names": [Identity::Observer.common_name()] }),
        ];
        let mut policies = vec![
            json!({ "id": "world", "rules": ["world", "world-out"], "subjects": ["world"] }),
            json!({ "id": "observer", "rules": ["observer-in", "observer-presence", "observer-out", "anyone-out"], "subjects": ["observer"] }),
        ];
        let mut robot_subjects = Vec::new();
        for r in (0..self.robots).map(RobotId) {
            let id = format!("robot-{r}");
            let own_radio = k.radio_from(r);
            rules.push(rule(&format!("{id}-put"), "ingress", &["put"], vec![k.key(Key::Act(r)), own_radio]));
            rules.push(rule(&format!("{id}-sub"), "ingress", &["declare_subscriber"], vec![k.key(Key::Sense(r))]));
            rules.push(rule(
                &format!("{id}-token"),
                "ingress",
                &["liveliness_token"],
                vec![k.presence(Presence::Robot(r))],
            ));
            rules.push(rule(&format!("{id}-in"), "egress", &["put"], vec![k.key(Key::Sense(r))]));
            subjects.push(json!({ "id": id, "cert_common_names": [Identity::Robot(r).common_name()] }));
            policies.push(json!({
                "id": id,
                "rules": [format!("{id}-put"), format!("{id}-sub"), format!("{id}-token"), format!("{id}-in")],
                "subjects": [id],
            }));
            robot_subjects.push(id);
        }
        if !self.hubs.is_empty() {
            let alive_read = ["declare_liveliness_subscriber", "liveliness_query"];
            let mut hub_subjects = Vec::new();
            for range in &self.hubs {
                let h = range.hub();
                let id = format!("hub-{range}");
                let up = k.key(Key::HubUp(h));
                let down = k.key(Key::HubDown(h));
                rules.push(rule(&format!("{id}-put"), "ingress", &["put"], vec![up]));
                rules.push(rule(&format!("{id}-sub"), "ingress", &["declare_subscriber"], vec![down.clone()]));
                rules.push(rule(
                    &format!("{id}-token"),
                    "ingress",
                    &["liveliness_token"],
                    vec![k.presence(Presence::Hub(h))],
                ));
                rules.push(rule(&format!("{id}-in"), "egress", &["put"], vec![down]));
                subjects.push(json!({ "id": id, "cert_common_names": [Identity::Hub(*range).common_name()] }));
                policies.push(json!({
                    "id": id,
                    "rules": [format!("{id}-put"), format!("{id}-sub"), format!("{id}-token"), format!("{id}-in")],
                    "subjects": [id],
                }));
                hub_subjects.push(id);
            }
            rules.push(rule("hub-presence", "ingress", &alive_read, vec![alive.clone()]));
            policies.push(json!({ "id": "hubs", "rules": ["hub-presence", "anyone-out"], "subjects": hub_subjects }));
        }
        if !robot_subjects.is_empty() {
            policies.push(json!({
                "id": "robots",
                "rules": ["robot-hear", "robot-presence", "robot-out", "anyone-out"],
                "subjects": robot_subjects,
            }));
        }
        json!({
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ikt_wire::cells::Cell;
    use ikt_wire::keys::{Presence, RadioKind, RunName};
    use zenoh::key_expr::KeyExpr;

    /// Every rule's key expressions, as zenoh reads them, cover exactly the
    /// keys the typed model says: a change to the key layout in `keys.rs`
    /// cannot silently open or close the access rules.
    #[test]
    fn access_rule_expressions_cover_exactly_their_keys() {
        let k = Keys::new(RunName::new("r1").unwrap());
        let other = Keys::new(RunName::new("r2").unwrap());
        let ke = |s: String| KeyExpr::new(s).expect("a valid key expression");
        let mut keys = vec![Key::Telemetry];
        for r in [0u16, 1, 7] {
            let r = RobotId(r);
            keys.extend([Key::Sense(r), Key::Act(r)]);
            for kind in [RadioKind::Query, RadioKind::Response] {
                for cell in [Cell { x: 0, y: 0 }, Cell { x: 3, y: 12 }] {
                    keys.push(Key::Radio { kind, cell, sender: r });
                }
            }
        }
        for r in [0u16, 1, 7].map(RobotId) {
            let from = ke(k.radio_from(r));
            for key in &keys {
                let mine = matches!(key, Key::Radio { sender, .. } if *sender == r);
                assert_eq!(from.intersects(&ke(k.key(*key))), mine, "radio_from({r}) and {key:?}");
                assert!(!from.intersects(&ke(other.key(*key))), "another run's {key:?}");
            }
            assert!(!from.intersects(&ke(k.presence(Presence::Robot(r)))));
        }
        let all = ke(k.whole_run());
        for key in &keys {
            assert!(all.intersects(&ke(k.key(*key))) && !all.intersects(&ke(other.key(*key))), "{key:?}");
        }
        let radio = ke(k.pattern(Pattern::AllRadio));
        for key in &keys {
            assert_eq!(radio.intersects(&ke(k.key(*key))), matches!(key, Key::Radio { .. }), "{key:?}");
        }
        let alive = ke(k.all_presence());
        assert!(alive.intersects(&ke(k.presence(Presence::World))));
        assert!(alive.intersects(&ke(k.presence(Presence::Robot(RobotId(3))))));
        assert!(keys.iter().all(|key| !alive.intersects(&ke(k.key(*key)))));
    }

    #[test]
    fn common_names_read_back_and_a_client_accepts_only_its_own_servers() {
        let all = [
            Identity::World,
            Identity::Router,
            Identity::Observer,
            Identity::Robot(RobotId(7)),
            Identity::Hub("0-19".parse().unwrap()),
        ];
        for who in all {
            assert_eq!(Identity::from_common_name(&who.common_name()), Some(who), "{who}");
        }
        for bad in ["ikt-hub-0", "ikt-hub-019", "ikt-hub-00-19", "ikt-robot-07", "ikt-robot-x", "world", "ikt-hub-9-0"]
        {
            assert_eq!(Identity::from_common_name(bad), None, "{bad}");
        }
        let robot = |r| Identity::Robot(RobotId(r));
        let hub = |s: &str| Identity::Hub(s.parse().unwrap());
        assert!(robot(3).may_connect_to(Identity::World) && robot(3).may_connect_to(Identity::Router));
        assert!(robot(3).may_connect_to(hub("0-4")) && !robot(7).may_connect_to(hub("0-4")), "only its own hub");
        assert!(!robot(3).may_connect_to(robot(4)) && !robot(3).may_connect_to(Identity::Observer));
        assert!(!hub("0-4").may_connect_to(hub("5-9")) && hub("0-4").may_connect_to(Identity::World));
        assert!(Identity::World.may_connect_to(Identity::Router) && !Identity::World.may_connect_to(hub("0-4")));
        assert!(!Identity::Observer.may_connect_to(hub("0-4")));
    }

    #[test]
    fn files_are_named_by_identity_and_missing_ones_are_named() {
        let d = TlsDir::new("/nonexistent/certs");
        assert_eq!(d.cert(Identity::Robot(RobotId(3))), Path::new("/nonexistent/certs/robot-3.crt"));
        assert_eq!(d.key(Identity::World), Path::new("/nonexistent/certs/world.key"));
        assert_eq!(Identity::Robot(RobotId(12)).common_name(), "ikt-robot-12");
        let e = d.files(Identity::World).unwrap_err();
        assert!(e.contains("ca.crt is missing"), "{e}");
        assert!(Identity::World.serves() && !Identity::Robot(RobotId(0)).serves());
    }

    #[test]
    fn acl_gives_each_robot_its_own_keys_only() {
        let hubs = HubRange::parse_list("0-0,1-1").unwrap();
        let g = Guard { keys: Keys::new(RunName::new("r1").unwrap()), robots: 2, hubs };
        let acl = g.access_control();
        assert_eq!(acl["default_permission"], "deny");
        let rules = acl["rules"].as_array().unwrap();
        let find = |id: &str| rules.iter().find(|r| r["id"] == id).unwrap().clone();
        assert_eq!(find("robot-1-put")["key_exprs"], json!(["ikt/r1/world/act/1", "ikt/r1/radio/*/*/*/1"]));
        assert_eq!(find("robot-0-sub")["key_exprs"], json!(["ikt/r1/world/sense/0"]));
        assert_eq!(find("robot-0-in")["flows"], json!(["egress"]));
        assert_eq!(find("hub-1-1-put")["key_exprs"], json!(["ikt/r1/hub/1/up"]));
        assert_eq!(find("hub-1-1-sub")["key_exprs"], json!(["ikt/r1/hub/1/down"]));
        assert_eq!(find("hub-0-0-token")["key_exprs"], json!(["ikt/r1/alive/hub/0"]));
        let hub_cn =
            |cn: &str| acl["subjects"].as_array().unwrap().iter().any(|s| s["cert_common_names"] == json!([cn]));
        assert!(hub_cn("ikt-hub-1-1") && !hub_cn("ikt-hub-1") && !hub_cn("ikt-hub-0-1"), "only the planned ranges");
        let no_hubs = Guard { hubs: vec![], ..g.clone() }.access_control();
        assert!(
            !no_hubs["rules"].as_array().unwrap().iter().any(|r| r["id"] == "hub-0-0-put"),
            "no hubs, no hub rules"
        );
        let subjects = acl["subjects"].as_array().unwrap();
        assert!(subjects.iter().any(|s| s["cert_common_names"] == json!(["ikt-robot-1"])));
        // It is a valid zenoh access_control section.
        let mut c = zenoh::Config::default();
        c.insert_json5("access_control", &acl.to_string()).unwrap();
    }
}
