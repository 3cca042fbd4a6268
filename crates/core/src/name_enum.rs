//! Enums of names users type: [`name_enum!`](crate::name_enum) declares one from a single list
//! `Variant => "name"`, so the name, the parsed spellings and the serialised form cannot drift
//! apart.

/// Declares a fieldless enum whose variants are chosen by name, from one list.
///
/// ```
/// rfx_core::name_enum! {
///     /// A colour.
///     #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
///     pub enum Colour as "colour" {
///         /// Red.
///         #[default]
///         Red => "red",
///         /// Dark blue; also parsed from `"navy"`.
///         DarkBlue => "dark-blue" | "navy",
///     }
/// }
///
/// assert_eq!(Colour::ALL, [Colour::Red, Colour::DarkBlue]);
/// assert_eq!(Colour::DarkBlue.name(), "dark-blue");
/// assert_eq!(Colour::DarkBlue.to_string(), "dark-blue");
/// assert_eq!(" Navy ".parse::<Colour>()?, Colour::DarkBlue);
/// let err = "green".parse::<Colour>().unwrap_err().to_string();
/// assert!(err.contains("red") && err.contains("dark-blue"), "{err}");
/// # Ok::<(), rfx_core::Error>(())
/// ```
///
/// It generates, from the list:
/// - the enum, with the given attributes (derives, docs) and each variant's attributes (docs,
///   `#[default]`); it must derive `Clone` and `Copy`;
/// - `NAMES` (the first name of every variant, in declaration order), `ALL` (every variant,
///   in declaration order, or in the order of a trailing `order = [A, B, …];`), `name()` and
///   `names()`;
/// - `Display` (the name) and `FromStr`: trimmed, ASCII-case-insensitive, accepting the name
///   and every alias after `|`; an unknown string is
///   [`Error::unknown`](crate::Error::unknown)`(what, s, &NAMES)`, `what` being the literal
///   after `as`;
/// - `Serialize` as the name and `Deserialize` from the name or an alias (exactly as spelled),
///   with serde's unknown-variant error listing the names. Serialisation goes through serde's
///   unit-variant calls, as `#[derive(Serialize, Deserialize)]` with the same names would.
#[macro_export]
macro_rules! name_enum {
    (@all [$($variant:ident),+]) => { [$(Self::$variant),+] };
    (@all [$($variant:ident),+] [$($ordered:ident),+]) => { [$(Self::$ordered),+] };
    (
        $(#[$meta:meta])*
        $vis:vis enum $name:ident as $what:literal {
            $(
                $(#[$vmeta:meta])*
                $variant:ident => $primary:literal $(| $alias:literal)*
            ),+ $(,)?
        }
        $(order = [$($ordered:ident),+ $(,)?];)?
    ) => {
        $(#[$meta])*
        $vis enum $name {
            $(
                $(#[$vmeta])*
                $variant,
            )+
        }

        impl $name {
            /// Every name, in declaration order.
            pub const NAMES: [&'static str; [$(stringify!($variant)),+].len()] = [$($primary),+];

            /// Every variant.
            pub const ALL: [$name; [$(stringify!($variant)),+].len()] =
                $crate::name_enum!(@all [$($variant),+] $([$($ordered),+])?);

            /// The name users type (and the serialised form).
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $primary,)+
                }
            }

            /// Every valid name, in declaration order.
            pub fn names() -> ::std::vec::Vec<&'static str> {
                $name::NAMES.to_vec()
            }
        }

        impl ::std::fmt::Display for $name {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl ::std::str::FromStr for $name {
            type Err = $crate::Error;

            fn from_str(s: &str) -> ::std::result::Result<Self, $crate::Error> {
                let key = s.trim();
                $(
                    if key.eq_ignore_ascii_case($primary)
                        $(|| key.eq_ignore_ascii_case($alias))*
                    {
                        return Ok($name::$variant);
                    }
                )+
                Err($crate::Error::unknown($what, s, &$name::NAMES))
            }
        }

        impl $crate::__private::serde::Serialize for $name {
            fn serialize<S>(&self, serializer: S) -> ::std::result::Result<S::Ok, S::Error>
            where
                S: $crate::__private::serde::Serializer,
            {
                serializer.serialize_unit_variant(
                    stringify!($name),
                    *self as u32,
                    self.name(),
                )
            }
        }

        impl<'de> $crate::__private::serde::Deserialize<'de> for $name {
            fn deserialize<D>(deserializer: D) -> ::std::result::Result<Self, D::Error>
            where
                D: $crate::__private::serde::Deserializer<'de>,
            {
                use $crate::__private::serde::de;

                const DECLARED: &[$name] = &[$($name::$variant),+];

                fn from_name<E: de::Error>(v: &str) -> ::std::result::Result<$name, E> {
                    $(
                        if v == $primary $(|| v == $alias)* {
                            return Ok($name::$variant);
                        }
                    )+
                    Err(E::unknown_variant(v, &$name::NAMES))
                }

                struct Variant($name);

                struct VariantVisitor;

                impl<'de> de::Visitor<'de> for VariantVisitor {
                    type Value = Variant;

                    fn expecting(
                        &self,
                        f: &mut ::std::fmt::Formatter<'_>,
                    ) -> ::std::fmt::Result {
                        f.write_str("variant identifier")
                    }

                    fn visit_u64<E: de::Error>(self, v: u64) -> ::std::result::Result<Variant, E> {
                        match usize::try_from(v).ok().and_then(|i| DECLARED.get(i)) {
                            Some(variant) => Ok(Variant(*variant)),
                            None => Err(E::invalid_value(
                                de::Unexpected::Unsigned(v),
                                &format!("variant index 0 <= i < {}", DECLARED.len()).as_str(),
                            )),
                        }
                    }

                    fn visit_str<E: de::Error>(self, v: &str) -> ::std::result::Result<Variant, E> {
                        from_name(v).map(Variant)
                    }

                    fn visit_bytes<E: de::Error>(
                        self,
                        v: &[u8],
                    ) -> ::std::result::Result<Variant, E> {
                        match ::std::str::from_utf8(v) {
                            Ok(s) => from_name(s).map(Variant),
                            Err(_) => Err(E::unknown_variant(
                                &String::from_utf8_lossy(v),
                                &$name::NAMES,
                            )),
                        }
                    }
                }

                impl<'de> de::Deserialize<'de> for Variant {
                    fn deserialize<D>(deserializer: D) -> ::std::result::Result<Self, D::Error>
                    where
                        D: de::Deserializer<'de>,
                    {
                        deserializer.deserialize_identifier(VariantVisitor)
                    }
                }

                struct EnumVisitor;

                impl<'de> de::Visitor<'de> for EnumVisitor {
                    type Value = $name;

                    fn expecting(
                        &self,
                        f: &mut ::std::fmt::Formatter<'_>,
                    ) -> ::std::fmt::Result {
                        f.write_str(concat!("enum ", stringify!($name)))
                    }

                    fn visit_enum<A>(self, data: A) -> ::std::result::Result<$name, A::Error>
                    where
                        A: de::EnumAccess<'de>,
                    {
                        let (Variant(value), variant) = data.variant()?;
                        de::VariantAccess::unit_variant(variant)?;
                        Ok(value)
                    }
                }

                deserializer.deserialize_enum(stringify!($name), &$name::NAMES, EnumVisitor)
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use crate::Error;

    crate::name_enum! {
        /// A test enum.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub enum Fruit as "fruit" {
            /// An apple.
            Apple => "apple",
            /// A blood orange.
            #[default]
            BloodOrange => "blood-orange" | "orange" | "blood_orange",
            /// A kiwi.
            Kiwi => "kiwi",
        }
        order = [Kiwi, Apple, BloodOrange];
    }

    crate::name_enum! {
        /// Declaration order.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        enum Plain as "plain" {
            /// One.
            One => "one",
            /// Two.
            Two => "two",
        }
    }

    #[test]
    fn lists_follow_the_declaration_and_the_order() {
        assert_eq!(Fruit::NAMES, ["apple", "blood-orange", "kiwi"]);
        assert_eq!(Fruit::names(), vec!["apple", "blood-orange", "kiwi"]);
        assert_eq!(Fruit::ALL, [Fruit::Kiwi, Fruit::Apple, Fruit::BloodOrange]);
        assert_eq!(Plain::ALL, [Plain::One, Plain::Two]);
        assert_eq!(Plain::names(), Plain::NAMES);
        assert_eq!(Fruit::default(), Fruit::BloodOrange);
        assert_eq!(Fruit::BloodOrange.to_string(), "blood-orange");
    }

    #[test]
    fn every_name_round_trips_through_from_str_and_serde() {
        for f in Fruit::ALL {
            assert_eq!(f.name().parse::<Fruit>().unwrap(), f);
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(json, format!("\"{}\"", f.name()));
            assert_eq!(serde_json::from_str::<Fruit>(&json).unwrap(), f);
            let value: Fruit = serde_json::from_value(serde_json::json!(f.name())).unwrap();
            assert_eq!(value, f);
        }
        for p in Plain::ALL {
            assert_eq!(p.to_string().parse::<Plain>().unwrap(), p);
        }
    }

    #[test]
    fn parsing_is_trimmed_case_insensitive_and_takes_aliases() {
        assert_eq!(" APPLE\n".parse::<Fruit>().unwrap(), Fruit::Apple);
        assert_eq!("Blood-Orange".parse::<Fruit>().unwrap(), Fruit::BloodOrange);
        assert_eq!("orange".parse::<Fruit>().unwrap(), Fruit::BloodOrange);
        assert_eq!("BLOOD_ORANGE".parse::<Fruit>().unwrap(), Fruit::BloodOrange);
        assert_eq!(
            serde_json::from_str::<Fruit>("\"orange\"").unwrap(),
            Fruit::BloodOrange
        );
    }

    #[test]
    fn unknown_names_list_the_choices() {
        match "pear".parse::<Fruit>() {
            Err(Error::UnknownName { kind, name, valid }) => {
                assert_eq!(kind, "fruit");
                assert_eq!(name, "pear");
                assert_eq!(valid, ["apple", "blood-orange", "kiwi"]);
            }
            other => panic!("{other:?}"),
        }
        let err = serde_json::from_str::<Fruit>("\"pear\"")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown variant `pear`")
                && err.contains("`apple`, `blood-orange`, `kiwi`"),
            "{err}"
        );
        // Serde spellings are exact, as with a derived implementation.
        assert!(serde_json::from_str::<Fruit>("\"Apple\"").is_err());
    }

    /// Every name of `T` serialises as the string `#[serde(rename_all = "kebab-case")]` gave it
    /// and parses back, by serde and by `FromStr` in any case; unknown names list `names`.
    fn check_enum<T>(all: &[T], serde_names: &[&str], names: &[&str], what: &str)
    where
        T: Copy
            + PartialEq
            + std::fmt::Debug
            + std::fmt::Display
            + std::str::FromStr<Err = Error>
            + serde::Serialize
            + serde::de::DeserializeOwned,
    {
        assert_eq!(all.len(), serde_names.len());
        for (&x, name) in all.iter().zip(serde_names) {
            assert_eq!(serde_json::to_string(&x).unwrap(), format!("\"{name}\""));
            assert_eq!(
                serde_json::from_str::<T>(&format!("\"{name}\"")).unwrap(),
                x
            );
            assert_eq!(x.to_string(), *name);
            assert_eq!(name.to_ascii_uppercase().parse::<T>().unwrap(), x);
        }
        match "no-such-name".parse::<T>() {
            Err(Error::UnknownName { kind, valid, .. }) => {
                assert_eq!(kind, what);
                assert_eq!(valid, names);
            }
            other => panic!("{other:?}"),
        }
        let err = serde_json::from_str::<T>("\"no-such-name\"").unwrap_err();
        assert!(
            err.to_string().contains(&format!("`{}`", names[0])),
            "{err}"
        );
    }

    #[test]
    fn the_crate_enums_keep_their_names_and_messages() {
        use crate::explore::ZeroShotPlanner;
        use crate::model::ModelKind;
        use crate::model::{CalibrationMethod, KernelKind};
        use crate::plan::{RobustStrategy, Strategy};
        check_enum(
            &KernelKind::ALL,
            &["rbf", "matern52"],
            &KernelKind::NAMES,
            "kernel",
        );
        check_enum(
            &CalibrationMethod::ALL,
            &["scale", "isotonic", "gp-beta", "none"],
            &CalibrationMethod::NAMES,
            "calibration method",
        );
        check_enum(
            &ModelKind::ALL,
            &["gp", "sparse-gp", "ensemble"],
            &ModelKind::NAMES,
            "model",
        );
        check_enum(
            &ZeroShotPlanner::ALL,
            &["mean", "pessimistic"],
            &["mean", "pessimistic"],
            "zero-shot planner",
        );
        check_enum(
            &RobustStrategy::ALL,
            &[
                "rh-ucrl",
                "h-ucrl",
                "maximin",
                "best-response",
                "domain-randomization",
                "epopt",
            ],
            &[
                "rh-ucrl",
                "best-response",
                "maximin",
                "h-ucrl",
                "domain-randomization",
                "epopt",
            ],
            "robust strategy",
        );
        check_enum(
            &Strategy::ALL,
            &["opax", "orx", "mean", "pets", "random", "hucrl"],
            &Strategy::NAMES,
            "strategy",
        );
        // Spellings accepted before the names had one list.
        let hucrl: RobustStrategy = serde_json::from_str("\"hucrl\"").unwrap();
        assert_eq!(hucrl, RobustStrategy::Hucrl);
        for (s, r) in [
            ("rh_ucrl", RobustStrategy::RhUcrl),
            ("RhUcrl", RobustStrategy::RhUcrl),
            ("Best_Response", RobustStrategy::BestResponse),
            ("domain_randomisation", RobustStrategy::DomainRandomization),
            ("DR", RobustStrategy::DomainRandomization),
        ] {
            assert_eq!(s.parse::<RobustStrategy>().unwrap(), r, "{s}");
        }
        assert_eq!("se".parse::<KernelKind>().unwrap(), KernelKind::Rbf);
        assert_eq!(
            "Matern-5/2".parse::<KernelKind>().unwrap(),
            KernelKind::Matern52
        );
    }
}
