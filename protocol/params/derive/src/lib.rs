//! `#[derive(Params)]`: a configuration struct whose every field declares itself once.
//!
//! ```ignore
//! #[derive(Serialize, Deserialize, Params)]
//! #[serde(default, deny_unknown_fields)]
//! /// Kinematic auxiliary controller (eq 30).
//! pub struct KinematicConfig {
//!     /// Gain k1 on the along-track error x_e.
//!     #[param(default = 50.0, unit = "1/s", range = "[0, inf)")]
//!     pub k1: f64,
//!     /// A nested section (its own `[table]`).
//!     #[param(section)]
//!     pub clock: ClockConfig,
//!     /// Not a key: set by the caller.
//!     #[param(skip, default = 1e-3)]
//!     #[serde(skip)]
//!     pub dt: f64,
//! }
//! ```
//!
//! The derive writes `Default` (from each `default`; a section takes its own `Default`) and
//! `wmr_params::Params` (the range checks, the declarations the TOML and the docs are made
//! from). The field's doc comment is its description; the struct's is its section's.

use proc_macro::TokenStream;
use proc_macro2::TokenStream as Tokens;
use quote::quote;
use syn::{parse_macro_input, Attribute, Data, DeriveInput, Expr, Fields, LitStr};

/// Derives `Default` and `wmr_params::Params` from the `#[param(...)]` of every field.
#[proc_macro_derive(Params, attributes(param))]
pub fn derive_params(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    expand(&input)
        .unwrap_or_else(|e| e.to_compile_error())
        .into()
}

/// What one field declares.
struct Field {
    ident: syn::Ident,
    ty: syn::Type,
    doc: String,
    default: Option<Expr>,
    unit: String,
    range: Option<[f64; 2]>,
    closed: [bool; 2],
    section: bool,
    skip: bool,
}

fn doc_of(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs {
        if let syn::Meta::NameValue(nv) = &a.meta {
            if nv.path.is_ident("doc") {
                if let Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Str(s),
                    ..
                }) = &nv.value
                {
                    let v = s.value();
                    lines.push(v.strip_prefix(' ').unwrap_or(&v).trim_end().to_string());
                }
            }
        }
    }
    lines.join("\n").trim().to_string()
}

/// `"[0, inf)"` → the bounds and whether each is closed.
fn parse_range(lit: &LitStr) -> syn::Result<([f64; 2], [bool; 2])> {
    let s = lit.value();
    let s = s.trim();
    let err = || {
        syn::Error::new(
            lit.span(),
            "range is an interval: \"[lo, hi]\", \"(lo, hi)\", \"[lo, hi)\" or \"(lo, hi]\"; \
             inf for no bound",
        )
    };
    let lo_closed = match s.chars().next() {
        Some('[') => true,
        Some('(') => false,
        _ => return Err(err()),
    };
    let hi_closed = match s.chars().last() {
        Some(']') => true,
        Some(')') => false,
        _ => return Err(err()),
    };
    let inner = &s[1..s.len() - 1];
    let (lo, hi) = inner.split_once(',').ok_or_else(err)?;
    let num = |t: &str| -> syn::Result<f64> {
        match t.trim() {
            "inf" | "+inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            t => t.parse::<f64>().map_err(|_| err()),
        }
    };
    let bounds = [num(lo)?, num(hi)?];
    if bounds[0] > bounds[1] {
        return Err(syn::Error::new(lit.span(), "range: lo > hi"));
    }
    Ok((bounds, [lo_closed, hi_closed]))
}

fn field_of(f: &syn::Field) -> syn::Result<Field> {
    let ident = f.ident.clone().expect("named field");
    let mut out = Field {
        ident: ident.clone(),
        ty: f.ty.clone(),
        doc: doc_of(&f.attrs),
        default: None,
        unit: String::new(),
        range: None,
        closed: [true, true],
        section: false,
        skip: false,
    };
    let mut seen = false;
    for a in f.attrs.iter().filter(|a| a.path().is_ident("param")) {
        seen = true;
        a.parse_nested_meta(|meta| {
            if meta.path.is_ident("default") {
                out.default = Some(meta.value()?.parse::<Expr>()?);
            } else if meta.path.is_ident("unit") {
                out.unit = meta.value()?.parse::<LitStr>()?.value();
            } else if meta.path.is_ident("range") {
                let (r, c) = parse_range(&meta.value()?.parse::<LitStr>()?)?;
                out.range = Some(r);
                out.closed = c;
            } else if meta.path.is_ident("section") {
                out.section = true;
            } else if meta.path.is_ident("skip") {
                out.skip = true;
            } else {
                return Err(meta.error("expected default, unit, range, section or skip"));
            }
            Ok(())
        })?;
    }
    if !seen {
        return Err(syn::Error::new_spanned(
            &ident,
            "every field declares itself: #[param(default = …, unit = …, range = …)], \
             #[param(section)] or #[param(skip, default = …)]",
        ));
    }
    if out.section && (out.default.is_some() || out.range.is_some()) {
        return Err(syn::Error::new_spanned(
            &ident,
            "a section takes its defaults and ranges from its own declarations",
        ));
    }
    if !out.section && out.default.is_none() {
        return Err(syn::Error::new_spanned(
            &ident,
            "a parameter declares its default",
        ));
    }
    if !out.section && !out.skip && out.doc.is_empty() {
        return Err(syn::Error::new_spanned(
            &ident,
            "a parameter has a description: its doc comment",
        ));
    }
    Ok(out)
}

fn bound(v: f64) -> Tokens {
    if v == f64::INFINITY {
        quote!(f64::INFINITY)
    } else if v == f64::NEG_INFINITY {
        quote!(f64::NEG_INFINITY)
    } else {
        let l = proc_macro2::Literal::f64_suffixed(v);
        quote!(#l)
    }
}

fn type_name(ty: &syn::Type) -> String {
    quote!(#ty)
        .to_string()
        .replace(' ', "")
        .replace(';', "; ")
        .replace("::", "·")
        .rsplit('·')
        .next()
        .unwrap_or_default()
        .to_string()
}

fn expand(input: &DeriveInput) -> syn::Result<Tokens> {
    let name = &input.ident;
    let Data::Struct(data) = &input.data else {
        return Err(syn::Error::new_spanned(
            name,
            "Params is derived for structs",
        ));
    };
    let Fields::Named(named) = &data.fields else {
        return Err(syn::Error::new_spanned(name, "Params needs named fields"));
    };
    let fields = named
        .named
        .iter()
        .map(field_of)
        .collect::<syn::Result<Vec<_>>>()?;
    let section_doc = doc_of(&input.attrs);

    let defaults = fields.iter().map(|f| {
        let id = &f.ident;
        match &f.default {
            Some(e) => quote!(#id: #e),
            None => quote!(#id: ::core::default::Default::default()),
        }
    });

    let checks = fields.iter().filter(|f| !f.skip).map(|f| {
        let id = &f.ident;
        let key = id.to_string();
        if f.section {
            quote! {
                ::wmr_params::Params::check_ranges(&self.#id, &::wmr_params::join(path, #key))?;
            }
        } else if let Some(r) = &f.range {
            let range = range_tokens(r, &f.closed);
            quote! { ::wmr_params::check(&self.#id, &#range, path, #key)?; }
        } else {
            quote! {}
        }
    });

    let decls = fields.iter().filter(|f| !f.skip).map(|f| {
        let key = f.ident.to_string();
        let ty = &f.ty;
        let ty_name = type_name(ty);
        let doc = &f.doc;
        let unit = &f.unit;
        let range = match &f.range {
            Some(r) => {
                let t = range_tokens(r, &f.closed);
                quote!(Some(#t))
            }
            None => quote!(None),
        };
        let section = if f.section {
            quote!(Some(::wmr_params::Section {
                doc: <#ty as ::wmr_params::Params>::DOC,
                declarations: <#ty as ::wmr_params::Params>::declarations,
            }))
        } else {
            quote!(None)
        };
        quote! {
            ::wmr_params::Declaration {
                key: #key, ty: #ty_name, unit: #unit, range: #range, doc: #doc, section: #section,
            }
        }
    });

    let (imp, ty_g, wh) = input.generics.split_for_impl();
    Ok(quote! {
        impl #imp ::core::default::Default for #name #ty_g #wh {
            fn default() -> Self {
                Self { #(#defaults,)* }
            }
        }
        impl #imp ::wmr_params::Params for #name #ty_g #wh {
            const DOC: &'static str = #section_doc;
            fn check_ranges(&self, path: &str) -> ::core::result::Result<(), ::wmr_params::ParamError> {
                #(#checks)*
                Ok(())
            }
            fn declarations() -> ::std::vec::Vec<::wmr_params::Declaration> {
                ::std::vec![#(#decls),*]
            }
        }
    })
}

fn range_tokens(r: &[f64; 2], closed: &[bool; 2]) -> Tokens {
    let (lo, hi) = (bound(r[0]), bound(r[1]));
    let (lc, hc) = (closed[0], closed[1]);
    quote!(::wmr_params::Range { lo: #lo, hi: #hi, lo_closed: #lc, hi_closed: #hc })
}
