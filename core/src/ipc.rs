//! The iceoryx2 service variant fleets run on: iceoryx2's own inter-process
//! variant (`ipc::Service`: the same shared memory, connections, events and
//! storage, so its files and its tools are the same), with one difference:
//! the reference-counted bookkeeping iceoryx2 keeps for every loaned sample
//! comes from a per-thread pool instead of a fresh heap allocation.
//!
//! iceoryx2 0.10 wraps each loaned sample's state (where the chunk is, which
//! publisher to return it to) in its service's `ArcThreadSafetyPolicy`; for
//! `ipc::Service` that is an `Rc`, so every `loan_uninit` (and every
//! `send_copy`) allocates one. [`Pooled`] is the same single-threaded shared
//! pointer, but a block it frees goes to a free list of its thread, and the
//! next sample of the same size takes it back: after the first steps, a step
//! loop that loans a sample allocates nothing. Everything else is
//! `ipc::Service`'s, type for type.
//!
//! Every process of a fleet must use this one variant (`channels::Ipc`):
//! services are opened by variant.

use core::fmt::Debug;
use core::ops::Deref;
use core::ptr::NonNull;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_cal::arc_sync_policy::{ArcSyncPolicy, ArcSyncPolicyCreationError, LockGuard};
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    bag, dynamic_storage, event, hash, monitoring, reactor, resizable_shared_memory, serialize, shared_memory,
    static_storage, zero_copy_connection,
};
use std::alloc::Layout;
use std::cell::{Cell, RefCell};
use std::marker::PhantomData;

/// `ipc::Service` with pooled per-sample bookkeeping.
#[derive(Debug, Clone)]
pub struct Service {}

impl iceoryx2::service::Service for Service {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = event::recommended::Ipc;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = Pooled<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<Service> for Service {}

/// Freed blocks each thread keeps per size, at most (a bound on what a burst
/// of loans can leave behind; more are given back to the allocator).
const POOL_LIMIT: usize = 1024;

thread_local! {
    /// Free blocks by layout. A handful of layouts exist (one per kind of
    /// port state), so a list searched in order is enough.
    static FREE: RefCell<Vec<(Layout, Vec<NonNull<u8>>)>> = const { RefCell::new(Vec::new()) };
}

/// A block of `layout`, from this thread's pool if it has one.
fn take(layout: Layout) -> Option<NonNull<u8>> {
    let pooled = FREE
        .try_with(|f| f.borrow_mut().iter_mut().find(|(l, _)| *l == layout).and_then(|(_, blocks)| blocks.pop()))
        .ok()
        .flatten();
    // SAFETY: `layout` is of a sized type with a non-zero size (a counter and a value).
    pooled.or_else(|| NonNull::new(unsafe { std::alloc::alloc(layout) }))
}

/// Give a block of `layout` back to this thread's pool.
///
/// # Safety
/// `block` came from [`take`] with this `layout` and is no longer used.
unsafe fn give(block: NonNull<u8>, layout: Layout) {
    let kept = FREE
        .try_with(|f| {
            let mut f = f.borrow_mut();
            let at = match f.iter().position(|(l, _)| *l == layout) {
                Some(at) => at,
                None => {
                    f.push((layout, Vec::with_capacity(POOL_LIMIT)));
                    f.len() - 1
                }
            };
            let blocks = &mut f[at].1;
            let room = blocks.len() < POOL_LIMIT;
            if room {
                blocks.push(block);
            }
            room
        })
        // The thread is ending: its pool is gone.
        .unwrap_or(false);
    if !kept {
        // SAFETY: allocated with this layout by `take`.
        unsafe { std::alloc::dealloc(block.as_ptr(), layout) };
    }
}

struct Inner<T> {
    refs: Cell<usize>,
    value: T,
}

/// A single-threaded shared pointer (what `Rc` is to `ipc::Service`) whose
/// memory is recycled through its thread's pool. Like `Rc` it is neither
/// `Send` nor `Sync`, so the ports and samples of this variant stay on the
/// thread that made them.
pub struct Pooled<T> {
    inner: NonNull<Inner<T>>,
    _owns: PhantomData<Inner<T>>,
    _not_send: PhantomData<*const ()>,
}

impl<T> Pooled<T> {
    fn inner(&self) -> &Inner<T> {
        // SAFETY: alive while any Pooled pointing at it is.
        unsafe { self.inner.as_ref() }
    }

    fn new_value(value: T) -> Option<Pooled<T>> {
        let block = take(Layout::new::<Inner<T>>())?.cast::<Inner<T>>();
        // SAFETY: a fresh block of Inner<T>'s layout.
        unsafe { block.as_ptr().write(Inner { refs: Cell::new(1), value }) };
        Some(Pooled { inner: block, _owns: PhantomData, _not_send: PhantomData })
    }
}

impl<T> Clone for Pooled<T> {
    fn clone(&self) -> Self {
        let refs = &self.inner().refs;
        refs.set(refs.get() + 1);
        Pooled { inner: self.inner, _owns: PhantomData, _not_send: PhantomData }
    }
}

impl<T> Drop for Pooled<T> {
    fn drop(&mut self) {
        let refs = &self.inner().refs;
        refs.set(refs.get() - 1);
        if refs.get() == 0 {
            // SAFETY: the last pointer: drop the value, then recycle the block.
            unsafe {
                core::ptr::drop_in_place(self.inner.as_ptr());
                give(self.inner.cast(), Layout::new::<Inner<T>>());
            }
        }
    }
}

impl<T: Debug> Debug for Pooled<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pooled").field("value", &self.inner().value).finish()
    }
}

impl<T: Abandonable> Abandonable for Pooled<T> {
    unsafe fn abandon_in_place(this: NonNull<Self>) {
        // SAFETY: as `SingleThreaded` does: the last pointer abandons the
        // value (its memory is left as it is), any other only lets go.
        unsafe {
            let this = this.as_ptr();
            if (*this).inner().refs.get() == 1 {
                T::abandon_in_place(NonNull::from(&mut (*(*this).inner.as_ptr()).value));
            } else {
                core::ptr::drop_in_place(this);
            }
        }
    }
}

/// Access to a [`Pooled`] value.
pub struct Guard<'parent, T> {
    value: &'parent T,
}

impl<T> Deref for Guard<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.value
    }
}

impl<'parent, T: Send + Debug + Abandonable> LockGuard<'parent, T> for Guard<'parent, T> {}

impl<T: Send + Debug + Abandonable> ArcSyncPolicy<T> for Pooled<T> {
    type LockGuard<'parent>
        = Guard<'parent, T>
    where
        Self: 'parent,
        T: 'parent;

    fn new(value: T) -> Result<Self, ArcSyncPolicyCreationError> {
        Pooled::new_value(value).ok_or(ArcSyncPolicyCreationError::InsufficientResources)
    }

    fn lock(&self) -> Guard<'_, T> {
        Guard { value: &self.inner().value }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::rc::Rc;

    #[derive(Debug)]
    struct Probe(Rc<Cell<u32>>);
    impl Drop for Probe {
        fn drop(&mut self) {
            self.0.set(self.0.get() + 1);
        }
    }
    impl Abandonable for Probe {
        unsafe fn abandon_in_place(_: NonNull<Self>) {}
    }
    // SAFETY: a test value, used on one thread.
    unsafe impl Send for Probe {}

    #[test]
    fn the_value_lives_while_a_pointer_does_and_its_block_is_reused() {
        let drops = Rc::new(Cell::new(0));
        let a = <Pooled<Probe> as ArcSyncPolicy<Probe>>::new(Probe(drops.clone())).unwrap();
        let first = a.inner.cast::<u8>();
        let b = a.clone();
        drop(a);
        assert_eq!(drops.get(), 0);
        assert!(Rc::ptr_eq(&b.lock().0, &drops));
        drop(b);
        assert_eq!(drops.get(), 1);
        let c = <Pooled<Probe> as ArcSyncPolicy<Probe>>::new(Probe(drops.clone())).unwrap();
        assert_eq!(c.inner.cast::<u8>(), first, "the freed block is taken back");
        drop(c);
        assert_eq!(drops.get(), 2);
    }

    /// Every part but the shared pointer is `ipc::Service`'s: a new
    /// iceoryx2 that changes one of them fails here, not in a fleet.
    #[test]
    fn the_variant_is_iceoryx2s_ipc_but_for_its_pointer() {
        use iceoryx2::service::Service as S;
        use std::any::type_name;
        type I = iceoryx2::service::ipc::Service;
        type F = Service;
        macro_rules! same {
            ($($part:ident $(<$arg:ty>)?),*) => {$(
                assert_eq!(
                    type_name::<<F as S>::$part$(<$arg>)?>(),
                    type_name::<<I as S>::$part$(<$arg>)?>(),
                    stringify!($part)
                );
            )*};
        }
        same!(
            StaticStorage,
            ConfigSerializer,
            PersistentDynamicStorage<u64>,
            Bag,
            DynamicStorage<u64>,
            ServiceNameHasher,
            SharedMemory,
            ResizableSharedMemory,
            Connection,
            Event,
            Monitoring,
            Reactor,
            BlackboardMgmt<u64>,
            BlackboardPayload,
            UniqueId
        );
    }

    #[test]
    fn the_fleet_variant_carries_samples() {
        let fleet = format!("pooled-unit-{}", std::process::id());
        let claim = crate::isolation::Claim::take(&fleet, std::time::Duration::ZERO).unwrap();
        let node = iceoryx2::prelude::NodeBuilder::new()
            .config(&crate::channels::config(&fleet).unwrap())
            .create::<Service>()
            .unwrap();
        let name = format!("fleet/{fleet}/pooled");
        let service = node
            .service_builder(&name.as_str().try_into().unwrap())
            .publish_subscribe::<u64>()
            .open_or_create()
            .unwrap();
        let publisher = service.publisher_builder().create().unwrap();
        let subscriber = service.subscriber_builder().create().unwrap();
        for k in 0..100u64 {
            publisher.send_copy(k).unwrap();
            assert_eq!(*subscriber.receive().unwrap().unwrap().payload(), k);
        }
        drop((publisher, subscriber, service, node));
        claim.wipe();
    }
}
